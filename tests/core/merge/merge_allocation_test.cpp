// mergeDeltaMap and teamMergeTile run on the robot's loop: they must not touch the heap.

#include <gtest/gtest.h>

#include <vector>

#include "core/merge/delta_merge.h"
#include "core/merge/team_merge.h"
#include "tests/core/merge/merge_test_maps.h"
#include "tests/support/allocation_counter.h"

namespace deltamap::core {
namespace {

constexpr double kRes = 0.05;

TEST(MergeAllocationTest, DeltaAndTeamMergeAllocateNothing) {
  const GridGeometry g = GridGeometry::create({}, kRes, 200, 200).value();
  OccupancyGrid map(g, OccupancyGridOptions{});
  TimeMap time_map(g, TimeMapOptions{});
  const TriStateGrid delta = testing::makeWarehouse(80, 80, kRes, 4);
  const CellWindow window{10, 20, 42, 52};
  std::vector<std::int16_t> log_odds(static_cast<std::size_t>(window.width()) * window.height(),
                                     300);
  std::vector<std::uint8_t> times(log_odds.size(), 255);
  PeerTile tile;
  tile.window = window;
  tile.log_odds = log_odds.data();
  tile.time_quantized = times.data();
  time_map.step(100.0);  // ours is older: the peer's tile wins

  std::int64_t allocations = 0;
  Result<CellWindow> written = CellWindow{};
  Result<std::int64_t> taken = std::int64_t{0};
  {
    testing_support::AllocationScope scope;
    written = mergeDeltaMap(delta, Pose2{2.0, 1.5, 0.3}, &map, &time_map);
    taken = teamMergeTile(tile, &map, &time_map);
    allocations = scope.count();
  }
  ASSERT_TRUE(written.isOk());
  ASSERT_TRUE(taken.isOk());
  EXPECT_FALSE(written->empty());
  EXPECT_GT(*taken, 0);
  EXPECT_EQ(allocations, 0);
  // The counter does see allocations in this binary.
  testing_support::AllocationScope control;
  void* p = ::operator new(64);
  ::operator delete(p);
  EXPECT_EQ(control.count(), 1);
}

}  // namespace
}  // namespace deltamap::core
