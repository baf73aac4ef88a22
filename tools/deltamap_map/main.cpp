// deltamap-map: inspect, convert, compare and render ROS map_server maps.

#include <CLI/CLI.hpp>
#include <string>

#include "tools/deltamap_map/map_commands.h"
#ifdef DELTAMAP_HAVE_ALIGN
#include "tools/deltamap_map/align_command.h"
#endif

int main(int argc, char** argv) {
  CLI::App app{"deltamap-map: inspect, convert, compare and render ROS map_server maps"};
  app.require_subcommand(1);
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return "deltamap-map: " + std::string(e.what()) + " (see --help)\n";
  });
  deltamap::tools::addMapCommands(app);
#ifdef DELTAMAP_HAVE_ALIGN
  deltamap::tools::addAlignCommand(app);
#endif
  CLI11_PARSE(app, argc, argv);
  return 0;
}
