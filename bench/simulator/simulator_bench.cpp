// Benchmarks of the simulator: laser ray casting, dynamics steps and whole lockstep runs
// (speed-up of simulated over CPU time for three robots with laser and dynamics).
#include <benchmark/benchmark.h>

#include <filesystem>

#include "simulator/batch_runner/batch_runner.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/dynamics/diff_drive.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

class WorldCollisions final : public CollisionChecker {
 public:
  explicit WorldCollisions(const World* w) : w_(w) {}
  bool collides(double x, double y) const override { return w_->diskCollides(x, y, 0.25); }

 private:
  const World* w_;
};

void BM_LaserScan(benchmark::State& state) {
  const World world = *World::create(defaultLayout(), 1);
  LaserOptions o;
  o.beam_count = static_cast<int>(state.range(0));
  LaserModel laser(o, 1);
  core::Scan scan;
  double theta = 0.0;
  for (auto _ : state) {
    laser.simulate(world.truth(), {17.5, 3.0, theta}, nullptr, 0, 0, &scan);
    theta += 0.01;
    benchmark::DoNotOptimize(scan.ranges_m[90]);
  }
  state.SetItemsProcessed(state.iterations() * o.beam_count);
}
BENCHMARK(BM_LaserScan)->Arg(181)->Arg(361);

void BM_DiffDriveStep(benchmark::State& state) {
  const World world = *World::create(defaultLayout(), 1);
  WorldCollisions collisions(&world);
  // Circles of ~1 m radius in the free crossing at the centre; a new command at 10 Hz (each
  // one restarts CVODE, as the runner does when a brain changes its command).
  DiffDrive drive(DiffDriveOptions{}, {17.5, 16.5, 0.0});
  long k = 0;
  for (auto _ : state) {
    if (k % 10 == 0) drive.command((k / 10) % 2 == 0 ? 0.40 : 0.38, 0.4);
    drive.advance(0.01, &collisions);
    ++k;
  }
  benchmark::DoNotOptimize(drive.state().pose.x_m);
  if (drive.stalled()) state.SkipWithError("the robot hit something");
}
BENCHMARK(BM_DiffDriveStep);

// One lockstep run of simulated seconds range(0); counter sim_speed_up = simulated s per CPU s.
void runScenarioBench(benchmark::State& state, const char* brain, bool keep_time_map) {
  auto s = loadScenarioFile(std::string(DELTAMAP_SOURCE_DIR) + "/config/demo.yaml");
  if (!s) {
    state.SkipWithError(s.status().toString().c_str());
    return;
  }
  Scenario sc = *s;
  sc.duration_s = static_cast<double>(state.range(0));
  for (RobotSpec& r : sc.robots) {
    r.brain = brain;
    if (std::string(brain) == "wander") r.brain_options["keep_time_map"] = keep_time_map;
  }
  RunnerOptions opt;
  opt.progress = false;
  opt.write_maps = false;
  const std::string dir = (std::filesystem::temp_directory_path() / "deltamap_bench_sim").string();
  std::uint64_t seed = 1;
  for (auto _ : state) {
    RunResult r;
    const core::Status st = runOnce(sc, seed++, dir, opt, &r, nullptr);
    if (!st) {
      state.SkipWithError(st.toString().c_str());
      break;
    }
  }
  state.counters["sim_speed_up"] = benchmark::Counter(
      sc.duration_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  std::filesystem::remove_all(dir);
}

void BM_ThreeRobotsLaserDynamics(benchmark::State& state) {
  runScenarioBench(state, "wander", false);
}
BENCHMARK(BM_ThreeRobotsLaserDynamics)->Arg(300)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_ThreeRobotsWithTimeMaps(benchmark::State& state) {
  runScenarioBench(state, "wander", true);
}
BENCHMARK(BM_ThreeRobotsWithTimeMaps)->Arg(300)->Unit(benchmark::kMillisecond)->Iterations(2);

// The full pipeline per robot (pose tracking, time-map, Δ-awareness, local Δ-mapping inline).
void BM_ThreeRobotsDeltaMapper(benchmark::State& state) {
  runScenarioBench(state, "delta_mapper", true);
}
BENCHMARK(BM_ThreeRobotsDeltaMapper)->Arg(120)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace deltamap::sim

BENCHMARK_MAIN();
