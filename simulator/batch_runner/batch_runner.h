#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/types/status.h"
#include "daemon/exchange/exchange_types.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/metrics/metrics.h"

namespace deltamap::sim {

// Per-robot figures of one run.
struct RobotRunResult {
  std::string name;
  std::string brain;
  double mean_error_m = 0.0;  // eq. 4 averaged over the recorded samples
  double max_error_m = 0.0;
  double final_error_m = 0.0;
  double distance_m = 0.0;  // ground-truth path length
  int stall_events = 0;
  int changes_touched = 0;  // a beam ended in or passed through the changed slot
  int changes_seen = 0;     // the change altered enough beams of one scan (ChangeObserver)
  int changes_scored = 0;   // seen changes whose 60 s deadline passed within the run
  int changes_mapped = 0;   // ... that were in the map, correctly, by then (surfaces ±1 cell)
  int changes_mapped_strict = 0;  // ... the same judged cell by cell
  // ... the same, judging the cells the laser's true rays observed since the change rather
  // than those the robot's time-map says it observed
  int changes_mapped_laser_observed = 0;
  std::int64_t cells_changed = 0;  // map cells whose state differs from M0 at the end
  std::int64_t false_changes = 0;  // ... where the world never changed (see FalseChangeCount)
  std::int64_t stale_cells = 0;    // cells the world changed that the map shows wrong at the end
  std::int64_t false_changes_tolerant = 0;  // false changes but surfaces one cell off
  double final_acceptance = -1.0;           // -1: the brain keeps no map
  // Map exchange (daemon::MapExchange counters), when the brain runs one.
  bool has_exchange = false;
  daemon::ExchangeCounters exchange;
  // The robot's final map + time-map sent whole on the same wire (every tile, compressed, in
  // map_tiles_t batches: encoded bytes), and as the raw layout (cells / 4 + cells bytes).
  std::int64_t whole_map_wire_bytes = 0;
  std::int64_t whole_map_raw_bytes = 0;
};

// Figures of one run (one seed).
struct RunResult {
  std::uint64_t seed = 0;
  double simulated_s = 0.0;
  double wall_s = 0.0;
  double speed_up = 0.0;
  int changes = 0;
  int containers_added = 0;
  int containers_removed = 0;
  std::uint64_t forklift_skipped = 0;
  bool forklift_body = false;  // the fork-lift drove (ForkliftMode::kBody)
  ForkliftStats forklift;      // its counters when it did
  std::vector<RobotRunResult> robots;
};

// Options of the runner that are not part of the scenario.
struct RunnerOptions {
  bool progress = true;    // progress bar with ETA on stderr
  bool write_maps = true;  // maps, time-maps and pictures at the end (and snapshots)
  int run_index = 0;       // for the progress bar: "run i/n"
  int run_count = 1;
};

// Series shared across runs for eq. 5 and the mean acceptance index.
struct TeamSeries {
  AveragedSeries localization_error;  // eq. 5 over robots and runs
  AveragedSeries acceptance;          // acceptance index over robots (with maps) and runs
};

// Runs one seed of a scenario in lockstep: N robots with CVODE dynamics, encoders and laser,
// each served through the simulated HAL to its RobotBrain, the forklift changing the world.
// Writes the run's outputs into run_dir (created). Deterministic from the seed.
core::Status runOnce(const Scenario& scenario, std::uint64_t seed, const std::string& run_dir,
                     const RunnerOptions& options, RunResult* result, TeamSeries* series);

// Writes a picture of the scenario's world as the runners build it from seed (PNG,
// scale pixels per grid cell): static structure black, filled slots green, empty slots pale
// green, slots the fork-lift cannot change grey; for the fork-lift body its dock (orange
// square) and each reachable slot's lane (a tick from its approach pose, blue where the lane
// runs through other slots); the robots' start poses (red circles with their heading).
core::Status saveLayoutPng(const Scenario& scenario, std::uint64_t seed, const std::string& path,
                           double scale = 2.0);

// Runs scenario.runs seeds (seed, seed + 1, ...) into out_dir/run-<seed>/ and writes
// out_dir/summary.yaml, out_dir/localization_error_eq5.csv and out_dir/acceptance_mean.csv.
core::Status runScenario(const Scenario& scenario, const std::string& out_dir, bool progress,
                         std::vector<RunResult>* results);

}  // namespace deltamap::sim
