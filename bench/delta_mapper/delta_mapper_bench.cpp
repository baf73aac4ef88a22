// Per-scan cost of the mapping pipeline (pose tracking + Δ-awareness + time-map) and the cost
// of one local Δ-mapping (100 scans: graph alignment, Δ-map, local map alignment, merge) on
// the paper's warehouse at 5 cm (700 x 700 cells), 361-beam LMS200 scans.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/world/world.h"

namespace {

using namespace deltamap;

struct Fixture {
  std::unique_ptr<sim::World> world;
  std::unique_ptr<core::OccupancyGrid> m0;
  std::vector<core::Scan> scans;
  std::vector<core::Pose2> poses;
  core::Pose2 mount;

  Fixture() {
    auto w = sim::World::create(sim::defaultLayout(), 1);
    world = std::make_unique<sim::World>(std::move(w).value());
    m0 = std::make_unique<core::OccupancyGrid>(world->geometry(), core::OccupancyGridOptions{});
    (void)m0->fromTriState(world->truth());
    // Two containers leave the row facing the corridor: the scans see a change.
    for (int i = 0; i < world->slotCount(); ++i) {
      const auto& win = world->slotWindow(i);
      double x, y;
      world->geometry().cellCenter({win.x0, win.y0}, &x, &y);
      if (y < 5.6 && x > 8.9 && x < 11.0) world->setSlotFilled(i, false);
    }
    sim::LaserOptions lo;
    lo.beam_count = 361;
    sim::LaserModel laser(lo, 3);
    mount = laser.mount();
    for (int k = 0; k < 240; ++k) {
      const core::Pose2 p{3.0 + 0.05 * k, 2.5, 0.0};
      core::Scan s;
      laser.simulate(world->truth(), p, nullptr, 0, 1000000 + 100000LL * k, &s);
      scans.push_back(s);
      poses.push_back(p);
    }
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

core::DeltaMapperOptions options() {
  core::DeltaMapperOptions o;
  o.tracker.T_robot_laser = fixture().mount;
  o.delta_mapping_enabled = false;  // the per-scan path only
  return o;
}

void BM_DeltaMapperOnScan(benchmark::State& state) {
  Fixture& f = fixture();
  auto mapper = std::move(core::DeltaMapper::create(options(), *f.m0)).value();
  core::Odometry odom;
  odom.stamp_us = f.scans[0].stamp_us;
  odom.pose = f.poses[0];
  mapper->initialize(f.poses[0], odom);
  std::size_t k = 0;
  core::TimestampUs t = f.scans[0].stamp_us;
  for (auto _ : state) {
    core::Scan s = f.scans[k];
    s.stamp_us = t;
    odom.stamp_us = t;
    odom.pose = f.poses[k];
    mapper->onOdometry(odom);
    benchmark::DoNotOptimize(mapper->onScan(s));
    t += 100000;
    if (++k == f.scans.size()) {  // drive back to the start without a time jump
      k = 0;
      state.PauseTiming();
      mapper->initialize(f.poses[0], odom);
      state.ResumeTiming();
    }
  }
  state.SetLabel("tracking + change detection + time-map, 361 beams, 700x700");
}
BENCHMARK(BM_DeltaMapperOnScan)->Unit(benchmark::kMicrosecond);

void BM_LocalDeltaMapping100Scans(benchmark::State& state) {
  Fixture& f = fixture();
  core::DeltaMapperOptions o = options();
  o.store.capacity = 100;
  o.store.min_travel_m = 0.04;
  core::ScanStore store(o.store);
  std::array<std::uint8_t, core::kMaxBeams> verdicts{};
  for (int k = 0; k < 240 && store.size() < 100; ++k) {
    // Mark the beams that see the emptied slots as disagreeing, as the detector would.
    verdicts.fill(0);
    for (int b = 0; b < f.scans[k].beam_count; ++b) {
      const double a = f.scans[k].angle(b);
      const double ex = f.poses[k].x_m + f.scans[k].ranges_m[b] * std::cos(a);
      if (f.scans[k].hasReturn(b) && ex > 8.9 && ex < 11.0 && a > 0.2) verdicts[b] = 2;
    }
    store.offer(f.poses[k], f.poses[k], f.scans[k], &verdicts);
  }
  core::LocalDeltaMappingJob job(f.m0->geometry(), o.grid, o.local, 100, f.mount);
  core::OccupancyGrid map = *f.m0;
  core::TimeMap time_map(map.geometry(), o.time_map);
  int accepted = 0;
  for (auto _ : state) {
    (void)job.load(store, *f.m0);
    (void)job.run();
    if (job.accepted()) {
      core::CellWindow changed;
      (void)job.mergeInto(&map, &time_map, &changed);
      ++accepted;
    }
  }
  state.counters["accepted"] = accepted;
  state.counters["scans"] = job.scanCount();
  state.SetLabel("load + graph alignment + Δ-map + local alignment + merge");
}
BENCHMARK(BM_LocalDeltaMapping100Scans)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
