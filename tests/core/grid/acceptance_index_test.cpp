#include "core/grid/acceptance_index.h"

#include <gtest/gtest.h>

#include <random>

namespace deltamap::core {
namespace {

GridGeometry geometry(int w, int h) {
  auto g = GridGeometry::create({0.0, 0.0, 0.0}, 0.05, w, h);
  EXPECT_TRUE(g.isOk());
  return *g;
}

TriStateGrid grid(int w, int h, std::uint8_t fill) {
  TriStateGrid t;
  t.geometry = geometry(w, h);
  t.cells.assign(static_cast<std::size_t>(w * h), fill);
  return t;
}

constexpr std::uint8_t kF = 0, kO = 1, kU = 2;

TEST(AcceptanceIndexTest, CountsAgreementAndIgnoresUnknown) {
  TriStateGrid a = grid(4, 1, kU), b = grid(4, 1, kU);
  a.cells = {kF, kO, kO, kU};
  b.cells = {kF, kO, kF, kO};
  auto r = acceptanceIndex(a, b);
  ASSERT_TRUE(r.isOk());
  EXPECT_EQ(r->agree, 2);
  EXPECT_EQ(r->disagree, 1);
  EXPECT_DOUBLE_EQ(r->index(), 2.0 / 3.0);
  // Symmetric.
  auto rb = acceptanceIndex(b, a);
  EXPECT_EQ(rb->agree, 2);
  EXPECT_EQ(rb->disagree, 1);
  // Nothing known in both: index 0.
  auto none = acceptanceIndex(grid(3, 3, kU), grid(3, 3, kF));
  ASSERT_TRUE(none.isOk());
  EXPECT_EQ(none->agree + none->disagree, 0);
  EXPECT_EQ(none->index(), 0.0);
}

TEST(AcceptanceIndexTest, GeometryMismatchNamesBothGeometries) {
  auto r = acceptanceIndex(grid(10, 8, kF), grid(8, 10, kF));
  ASSERT_FALSE(r.isOk());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("10x8"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("8x10"), std::string::npos) << r.status().message();
  OccupancyGrid ga(geometry(10, 8), OccupancyGridOptions{});
  OccupancyGrid gb(geometry(10, 9), OccupancyGridOptions{});
  auto ro = acceptanceIndex(ga, gb);
  ASSERT_FALSE(ro.isOk());
  EXPECT_NE(ro.status().message().find("10x9"), std::string::npos);
  TriStateGrid broken = grid(10, 8, kF);
  broken.cells.pop_back();
  EXPECT_FALSE(acceptanceIndex(broken, grid(10, 8, kF)).isOk());
}

TEST(AcceptanceIndexTest, WindowRestrictsTheCount) {
  TriStateGrid a = grid(10, 10, kF), b = grid(10, 10, kF);
  for (int x = 0; x < 10; ++x) b.cells[x] = kO;  // row 0 disagrees
  auto full = acceptanceIndex(a, b);
  EXPECT_EQ(full->agree, 90);
  EXPECT_EQ(full->disagree, 10);
  auto win = acceptanceIndex(a, b, CellWindow{2, 0, 5, 3});
  ASSERT_TRUE(win.isOk());
  EXPECT_EQ(win->agree, 6);
  EXPECT_EQ(win->disagree, 3);
  auto empty = acceptanceIndex(a, b, CellWindow{4, 4, 4, 9});
  ASSERT_TRUE(empty.isOk());
  EXPECT_EQ(empty->agree + empty->disagree, 0);
  auto outside = acceptanceIndex(a, b, CellWindow{5, 5, 11, 9});
  ASSERT_FALSE(outside.isOk());
  EXPECT_NE(outside.status().message().find("10x10"), std::string::npos);
}

TEST(AcceptanceIndexTest, OccupancyOverloadMatchesTriState) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> l(-500, 500);
  OccupancyGrid a(geometry(50, 40), OccupancyGridOptions{});
  OccupancyGrid b(geometry(50, 40), OccupancyGridOptions{});
  for (int i = 0; i < 2000; ++i) {
    a.setLogOdds(i, static_cast<std::int16_t>(l(rng)));
    b.setLogOdds(i, static_cast<std::int16_t>(l(rng)));
  }
  TriStateGrid ta, tb;
  a.toTriState(&ta);
  b.toTriState(&tb);
  auto ro = acceptanceIndex(a, b);
  auto rt = acceptanceIndex(ta, tb);
  ASSERT_TRUE(ro.isOk());
  ASSERT_TRUE(rt.isOk());
  EXPECT_EQ(ro->agree, rt->agree);
  EXPECT_EQ(ro->disagree, rt->disagree);
  // Brute force.
  std::int64_t agree = 0, disagree = 0;
  for (std::size_t i = 0; i < ta.cells.size(); ++i) {
    if (ta.cells[i] == kU || tb.cells[i] == kU) continue;
    (ta.cells[i] == tb.cells[i] ? agree : disagree)++;
  }
  EXPECT_EQ(rt->agree, agree);
  EXPECT_EQ(rt->disagree, disagree);
  EXPECT_GT(agree, 100);
  EXPECT_GT(disagree, 100);
}

}  // namespace
}  // namespace deltamap::core
