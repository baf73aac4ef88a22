#pragma once

#include <CLI/CLI.hpp>

namespace deltamap::tools {

// Registers `deltamap-map align A.yaml B.yaml`: finds the transform of B's world frame in A's
// (MapAligner, Hough spectrum + correlation, no prior unless --prior is given), prints it with
// the acceptance index and the decision, and with --out writes A merged with B. Exit status:
// 0 accepted, 2 refused by the acceptance gate, 1 on an error (one line on stderr).
void addAlignCommand(CLI::App& app);

}  // namespace deltamap::tools
