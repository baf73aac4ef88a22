#pragma once

#include <CLI/CLI.hpp>

namespace deltamap::tools {

// Registers the map subcommands of deltamap-map on app: info, convert, diff and png. Each
// prints its result to stdout; on an error it prints one line "deltamap-map: <message>" to
// stderr and throws CLI::RuntimeError(1), so the program exits non-zero.
void addMapCommands(CLI::App& app);

}  // namespace deltamap::tools
