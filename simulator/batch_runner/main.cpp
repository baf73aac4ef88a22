// deltamap-sim: runs a scenario of the multi-robot warehouse simulation in one process.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "simulator/batch_runner/batch_runner.h"
#include "simulator/batch_runner/robot_brain.h"
#include "simulator/batch_runner/scenario.h"

int main(int argc, char** argv) {
  CLI::App app{"deltamap-sim: lockstep simulation of a warehouse robot team (paper §5)"};
  std::string scenario_path;
  std::string out_dir;
  std::uint64_t seed = 0;
  double duration_s = 0.0;
  int runs = 0;
  bool quiet = false;
  std::string layout_path;
  std::string layout_png;
  app.add_option("scenario", scenario_path, "scenario YAML file (see config/)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--out", out_dir, "output folder (overrides the scenario's output_dir)");
  app.add_option("--seed", seed, "first seed (overrides the scenario's seed)");
  app.add_option("--duration", duration_s, "simulated seconds (overrides duration_s)")
      ->check(CLI::PositiveNumber);
  app.add_option("--runs", runs, "number of runs with seeds seed, seed+1, ...")
      ->check(CLI::Range(1, 1000));
  app.add_flag("-q,--quiet", quiet, "no progress bar");
  app.add_option("--layout", layout_path,
                 "layout YAML file (config/layouts/) replacing the scenario's layout; robots with "
                 "`start: auto` take the layout's start poses")
      ->check(CLI::ExistingFile);
  app.add_option("--layout-png", layout_png,
                 "write a picture of the scenario's world (as built for --seed) to this PNG and "
                 "exit");
  CLI11_PARSE(app, argc, argv);

  auto scenario = deltamap::sim::loadScenarioFile(scenario_path);
  if (!scenario) {
    std::fprintf(stderr, "deltamap-sim: %s\n", scenario.status().toString().c_str());
    return 2;
  }
  if (!layout_path.empty()) {
    auto s = deltamap::sim::replaceLayout(layout_path, &*scenario);
    if (!s) {
      std::fprintf(stderr, "deltamap-sim: %s\n", s.toString().c_str());
      return 2;
    }
  }
  if (!out_dir.empty()) scenario->output_dir = out_dir;
  if (app.count("--seed") > 0) scenario->seed = seed;
  if (duration_s > 0.0) scenario->duration_s = duration_s;
  if (runs > 0) scenario->runs = runs;
  if (auto s = scenario->validate(); !s) {
    std::fprintf(stderr, "deltamap-sim: %s\n", s.toString().c_str());
    return 2;
  }
  if (!layout_png.empty()) {
    auto s = deltamap::sim::saveLayoutPng(*scenario, scenario->seed, layout_png);
    if (!s) {
      std::fprintf(stderr, "deltamap-sim: %s\n", s.toString().c_str());
      return 1;
    }
    std::fprintf(stderr, "layout %s written to %s\n", scenario->layout.name.c_str(),
                 layout_png.c_str());
    return 0;
  }
  std::vector<deltamap::sim::RunResult> results;
  auto status = deltamap::sim::runScenario(*scenario, scenario->output_dir, !quiet, &results);
  if (!status) {
    std::fprintf(stderr, "deltamap-sim: %s\n", status.toString().c_str());
    return 1;
  }
  for (const auto& r : results) {
    std::fprintf(stderr, "run-%llu: %.0f s simulated in %.1f s (%.0fx), %d changes\n",
                 static_cast<unsigned long long>(r.seed), r.simulated_s, r.wall_s, r.speed_up,
                 r.changes);
    for (const auto& x : r.robots) {
      std::fprintf(stderr, "  %s: mean error %.3f m, max %.3f m, %.0f m driven, %d stalls\n",
                   x.name.c_str(), x.mean_error_m, x.max_error_m, x.distance_m, x.stall_events);
    }
  }
  std::fprintf(stderr, "outputs in %s\n", scenario->output_dir.c_str());
  return 0;
}
