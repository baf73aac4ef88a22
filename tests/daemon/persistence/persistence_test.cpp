#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "daemon/persistence/snapshot_codec.h"
#include "daemon/persistence/snapshot_store.h"
#include "daemon/persistence/snapshot_writer.h"
#include "hal/files/file_io.h"
#include "hal/files/ros_map.h"
#include "tests/daemon/support/temp_folder.h"
#include "tests/daemon/support/thread_allocation_counter.h"

namespace deltamap::daemon {
namespace {

using testing::TempFolder;

core::GridGeometry geometry(int w, int h) {
  return *core::GridGeometry::create({1.5, -2.0, 0.1}, 0.05, w, h);
}

struct Cells {
  std::vector<std::int16_t> log_odds;
  std::vector<double> stamps;  // TimeMap stamps; accumulator given separately
};

Cells sampleCells(std::int64_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  Cells c;
  c.log_odds.resize(static_cast<std::size_t>(n));
  c.stamps.resize(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    c.log_odds[i] = static_cast<std::int16_t>(static_cast<int>(rng() % 1001) - 500);
    c.stamps[i] = -3.0 + 0.001 * static_cast<double>(rng() % 5000);  // values exp(G - s)
  }
  return c;
}

SnapshotHeader sampleHeader(const core::GridGeometry& g, std::int64_t sequence) {
  SnapshotHeader h;
  h.robot_id = 3;
  h.sequence = sequence;
  h.stamp_us = 123456789;
  h.geometry = g;
  h.pose_valid = true;
  h.T_map_robot = {4.0, 5.0, -0.5};
  h.T_odom_robot = {-1.0, 0.25, 2.0};
  return h;
}

std::vector<std::uint8_t> encode(const SnapshotHeader& h, const Cells& c, double accumulator) {
  std::vector<std::uint8_t> out(snapshotBytes(h.geometry.cellCount()));
  encodeSnapshot(h, c.log_odds.data(), c.stamps.data(), accumulator, out.data());
  return out;
}

TEST(SnapshotCodecTest, RoundTripKeepsCellsTimeValuesAndPoses) {
  const core::GridGeometry g = geometry(37, 21);
  const Cells c = sampleCells(g.cellCount(), 1);
  const double accumulator = -2.5;
  const auto bytes = encode(sampleHeader(g, 42), c, accumulator);
  SnapshotHeader h;
  ASSERT_TRUE(decodeSnapshotHeader(bytes.data(), bytes.size(), 1 << 20, &h).isOk());
  EXPECT_EQ(h.robot_id, 3);
  EXPECT_EQ(h.sequence, 42);
  EXPECT_EQ(h.stamp_us, 123456789);
  EXPECT_TRUE(h.geometry.sameAs(g));
  EXPECT_TRUE(h.pose_valid);
  EXPECT_DOUBLE_EQ(h.T_map_robot.theta_rad, -0.5);
  EXPECT_DOUBLE_EQ(h.T_odom_robot.y_m, 0.25);
  std::vector<std::int16_t> log_odds(static_cast<std::size_t>(g.cellCount()));
  std::vector<double> values(log_odds.size());
  decodeSnapshotCells(bytes.data(), h, -500, 500, log_odds.data(), values.data());
  EXPECT_EQ(log_odds, c.log_odds);
  double worst = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double expected = std::min(1.0, std::exp(accumulator - c.stamps[i]));
    worst = std::max(worst, std::abs(values[i] - expected));
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(SnapshotCodecTest, RefusesTruncationsAndEveryFlippedByte) {
  const core::GridGeometry g = geometry(16, 9);
  const auto good = encode(sampleHeader(g, 1), sampleCells(g.cellCount(), 2), 0.0);
  SnapshotHeader h;
  for (std::size_t size :
       {std::size_t{0}, std::size_t{10}, kSnapshotHeaderBytes, good.size() / 2, good.size() - 1}) {
    const core::Status s = decodeSnapshotHeader(good.data(), size, 1 << 20, &h);
    EXPECT_FALSE(s.isOk()) << size;
    EXPECT_EQ(s.code(), core::StatusCode::kDataLoss) << size << " " << s.message();
  }
  std::vector<std::uint8_t> longer = good;
  longer.push_back(0);
  EXPECT_FALSE(decodeSnapshotHeader(longer.data(), longer.size(), 1 << 20, &h).isOk());
  for (std::size_t i = 0; i < good.size(); ++i) {
    std::vector<std::uint8_t> bad = good;
    bad[i] ^= 0x10;
    EXPECT_FALSE(decodeSnapshotHeader(bad.data(), bad.size(), 1 << 20, &h).isOk()) << i;
  }
  // A larger map than the memory bound is refused before its cells are touched.
  EXPECT_FALSE(decodeSnapshotHeader(good.data(), good.size(), 100, &h).isOk());
}

// Writes a valid snapshot file of sequence seq through the store.
void writeSnapshot(SnapshotStore* store, const core::GridGeometry& g, std::int64_t seq) {
  const auto bytes = encode(sampleHeader(g, seq), sampleCells(g.cellCount(), 7), 0.0);
  ASSERT_TRUE(store->write(seq, bytes.data(), bytes.size()).isOk());
}

TEST(SnapshotStoreTest, KeepsTheNewestAndRemovesStaleTemporaries) {
  TempFolder dir("snapshot_store");
  {
    std::ofstream(dir.file(".snapshot-0000000000000009.tmp")) << "half written";
    std::ofstream(dir.file("notes.txt")) << "not a snapshot";
  }
  auto store = SnapshotStore::open(dir.path() + "/robot/snapshots", 3);
  ASSERT_TRUE(store.isOk()) << store.status().toString();
  auto store2 = SnapshotStore::open(dir.path(), 3);
  ASSERT_TRUE(store2.isOk());
  EXPECT_EQ((*store2)->staleTemporariesRemoved(), 1);
  const core::GridGeometry g = geometry(20, 10);
  for (std::int64_t seq = 0; seq < 5; ++seq) writeSnapshot(store->get(), g, seq);
  const auto files = (*store)->list();
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0].sequence, 4);
  EXPECT_EQ(files[2].sequence, 2);
  EXPECT_EQ((*store)->nextSequence(), 5);
  auto loaded = loadNewestSnapshot(**store, 1 << 20, nullptr);
  ASSERT_TRUE(loaded.isOk());
  EXPECT_EQ(loaded->header.sequence, 4);
}

TEST(SnapshotStoreTest, NewestValidSkipsTornAndCorruptFilesWithALogLine) {
  TempFolder dir("snapshot_skip");
  auto store = SnapshotStore::open(dir.path(), 10);
  ASSERT_TRUE(store.isOk());
  const core::GridGeometry g = geometry(30, 30);
  writeSnapshot(store->get(), g, 1);
  writeSnapshot(store->get(), g, 2);
  writeSnapshot(store->get(), g, 3);
  {
    // Seq 3 torn (half its bytes), seq 2 corrupt (one byte flipped in the cells).
    auto bytes = hal::readFile((*store)->pathOf(3), 1 << 24);
    ASSERT_TRUE(bytes.isOk());
    std::ofstream(  // NOLINT: test helper
        (*store)->pathOf(3), std::ios::binary | std::ios::trunc)
        .write(bytes->data(), static_cast<std::streamsize>(bytes->size() / 2));
    auto two = hal::readFile((*store)->pathOf(2), 1 << 24);
    ASSERT_TRUE(two.isOk());
    (*two)[kSnapshotHeaderBytes + 17] ^= 0x01;
    std::ofstream((*store)->pathOf(2), std::ios::binary | std::ios::trunc)
        .write(two->data(), static_cast<std::streamsize>(two->size()));
  }
  std::vector<std::string> lines;
  auto loaded =
      loadNewestSnapshot(**store, 1 << 20, [&](const std::string& l) { lines.push_back(l); });
  ASSERT_TRUE(loaded.isOk());
  EXPECT_EQ(loaded->header.sequence, 1);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[0].find("torn"), std::string::npos) << lines[0];
  EXPECT_NE(lines[1].find("crc32"), std::string::npos) << lines[1];
}

TEST(SnapshotStoreTest, EmptyFolderHasNoSnapshot) {
  TempFolder dir("snapshot_empty");
  auto store = SnapshotStore::open(dir.path(), 2);
  ASSERT_TRUE(store.isOk());
  auto loaded = loadNewestSnapshot(**store, 1 << 20, nullptr);
  EXPECT_EQ(loaded.status().code(), core::StatusCode::kNotFound);
  EXPECT_EQ((*store)->nextSequence(), 0);
}

// A child process writes snapshots in a loop; the parent kills it with SIGKILL at random
// moments. After every kill each named snapshot verifies and the newest valid one is one the
// child finished (never a torn one), and the next open() removes the temporaries.
TEST(SnapshotStoreTest, KillNineAtAnyMomentNeverLeavesAnUnreadableSnapshot) {
  TempFolder dir("snapshot_kill");
  const core::GridGeometry g = geometry(400, 300);  // 720 kB per snapshot
  std::mt19937 rng(12345);
  std::int64_t newest_seen = -1;
  int kills_with_temporary = 0;
  for (int round = 0; round < 25; ++round) {
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      auto store = SnapshotStore::open(dir.path(), 3);
      if (!store.isOk()) _exit(3);
      const Cells cells = sampleCells(g.cellCount(), 11);
      std::vector<std::uint8_t> bytes(snapshotBytes(g.cellCount()));
      for (std::int64_t seq = (*store)->nextSequence();; ++seq) {
        encodeSnapshot(sampleHeader(g, seq), cells.log_odds.data(), cells.stamps.data(), 0.0,
                       bytes.data());
        if (!(*store)->write(seq, bytes.data(), bytes.size()).isOk()) _exit(4);
      }
    }
    // A snapshot takes ~7 ms to write here (~100 ms under TSan): kills land before, inside and
    // between writes.
    usleep(static_cast<useconds_t>(2000 + rng() % 300000));
    ASSERT_EQ(kill(child, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFSIGNALED(status)) << "child exited by itself with " << WEXITSTATUS(status);
    bool has_temporary = false;
    for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
      if (entry.path().filename().string().rfind(".snapshot-", 0) == 0) has_temporary = true;
    }
    kills_with_temporary += has_temporary ? 1 : 0;
    auto store = SnapshotStore::open(dir.path(), 3);
    ASSERT_TRUE(store.isOk());
    for (const SnapshotFile& f : (*store)->list()) {
      auto bytes = hal::readFile(f.path, 1 << 24);
      ASSERT_TRUE(bytes.isOk()) << f.path;
      SnapshotHeader h;
      const core::Status s = decodeSnapshotHeader(
          reinterpret_cast<const std::uint8_t*>(bytes->data()), bytes->size(), 1 << 20, &h);
      ASSERT_TRUE(s.isOk()) << "round " << round << " " << f.path << ": " << s.message();
      EXPECT_EQ(h.sequence, f.sequence);
    }
    auto loaded = loadNewestSnapshot(**store, 1 << 20, nullptr);
    if (loaded.isOk()) {
      EXPECT_GE(loaded->header.sequence, newest_seen);
      newest_seen = loaded->header.sequence;
    }
  }
  EXPECT_GE(newest_seen, 0) << "the child never finished a snapshot";
  std::printf("killed 25 writers: newest sequence %lld, %d kills left a temporary\n",
              static_cast<long long>(newest_seen), kills_with_temporary);
}

core::OccupancyGrid sampleMap(const core::GridGeometry& g) {
  core::OccupancyGrid map(g, core::OccupancyGridOptions{});
  for (std::int64_t i = 0; i < g.cellCount(); ++i) {
    map.setLogOdds(i, static_cast<std::int16_t>((i % 7 == 0) ? 400 : (i % 3 == 0 ? 0 : -400)));
  }
  return map;
}

TEST(SnapshotWriterTest, WritesWhatTheMapperHeldAndCapturesWithoutAllocating) {
  TempFolder dir("snapshot_writer");
  const core::GridGeometry g = geometry(64, 48);
  auto mapper = core::DeltaMapper::create(core::DeltaMapperOptions{}, sampleMap(g));
  ASSERT_TRUE(mapper.isOk());
  auto store = SnapshotStore::open(dir.path(), 2);
  ASSERT_TRUE(store.isOk());
  SnapshotWriter writer(store->get(), g, 5);
  std::int64_t allocations = 0;
  bool captured = false;
  {
    testing::ThreadAllocationScope scope;
    captured = writer.capture(**mapper, 1000, {1.0, 2.0, 0.5}, true);
    allocations = scope.count();
  }
  ASSERT_TRUE(captured);
  EXPECT_EQ(allocations, 0);
  writer.waitIdle();
  EXPECT_EQ(writer.stats().written, 1u) << writer.lastError();
  ASSERT_TRUE(writer.writeNow(**mapper, 2000, {1.0, 2.0, 0.5}, false).isOk());
  EXPECT_EQ(writer.stats().written, 2u);
  auto loaded = loadNewestSnapshot(**store, 1 << 20, nullptr);
  ASSERT_TRUE(loaded.isOk());
  EXPECT_EQ(loaded->header.sequence, 1);
  EXPECT_EQ(loaded->header.robot_id, 5);
  EXPECT_FALSE(loaded->header.pose_valid);
  EXPECT_DOUBLE_EQ(loaded->header.T_odom_robot.theta_rad, 0.5);
  std::vector<std::int16_t> log_odds(static_cast<std::size_t>(g.cellCount()));
  std::vector<double> values(log_odds.size());
  decodeSnapshotCells(loaded->bytes.data(), loaded->header, -500, 500, log_odds.data(),
                      values.data());
  EXPECT_EQ(log_odds, (*mapper)->map().data());
  for (std::size_t i = 0; i < values.size(); ++i) {
    ASSERT_NEAR(values[i], (*mapper)->timeMap().value(static_cast<std::int64_t>(i)), 1e-6);
  }
}

TEST(ExportMapsTest, WritesRosMapsAndPicturesThatLoadBack) {
  TempFolder dir("export_maps");
  const core::GridGeometry g = geometry(40, 30);
  const core::OccupancyGrid map = sampleMap(g);
  core::TimeMap time_map(g, core::TimeMapOptions{});
  time_map.step(300.0);  // every cell 0.5
  ASSERT_TRUE(exportMaps(map, time_map, dir.path() + "/out", 2).isOk());
  for (const char* name : {"r2_map.yaml", "r2_map.pgm", "r2_map.png", "r2_timemap.yaml",
                           "r2_timemap.pgm", "r2_timemap.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir.path() + "/out/" + name)) << name;
  }
  auto loaded = hal::loadRosMap(dir.path() + "/out/r2_map.yaml");
  ASSERT_TRUE(loaded.isOk()) << loaded.status().toString();
  core::TriStateGrid expected, back;
  map.toTriState(&expected);
  core::OccupancyGrid reread(g, core::OccupancyGridOptions{});
  ASSERT_TRUE(reread.fromProbability(*loaded).isOk());
  reread.toTriState(&back);
  EXPECT_EQ(back.cells, expected.cells);
  auto times = hal::loadRosMap(dir.path() + "/out/r2_timemap.yaml");
  ASSERT_TRUE(times.isOk()) << times.status().toString();
  EXPECT_EQ(times->cells[100], 50);
}

}  // namespace
}  // namespace deltamap::daemon
