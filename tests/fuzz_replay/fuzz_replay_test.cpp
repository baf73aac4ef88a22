// Runs every parser fuzz body of tests/fuzz/ (CARMEN lines, ROS map YAML, PGM, PNG, checked
// LCM decoding, mapping options, simulator layouts) on fixed seeds, deterministic mutations of
// them and random bytes, so the targets' invariants are checked in the normal suite (gcc,
// optionally ASan+UBSan) without clang. Regression inputs of fixed parser bugs live here too.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/types/scan.h"
#include "hal/carmen/carmen_log.h"
#include "hal/files/pgm_codec.h"
#include "hal/files/png_codec.h"
#include "tests/fuzz/app_config_fuzz_body.h"
#include "tests/fuzz/carmen_line_fuzz_body.h"
#include "tests/fuzz/config_delta_mapper_fuzz_body.h"
#include "tests/fuzz/exchange_on_message_fuzz_body.h"
#include "tests/fuzz/files_fuzz_body.h"
#include "tests/fuzz/lcm_checked_decode_fuzz_body.h"
#include "tests/fuzz/persistence_snapshot_fuzz_body.h"
#include "tests/fuzz/replay_builder_config_fuzz_body.h"
#include "tests/fuzz/replay_relations_fuzz_body.h"
#include "tests/fuzz/world_generator_fuzz_body.h"
#include "tests/fuzz/world_layout_fuzz_body.h"
#include "tests/fuzz_replay/exchange_seeds.h"
#include "tests/fuzz_replay/lcm_seeds.h"
#include "tests/fuzz_replay/replay_mutator.h"

namespace deltamap::fuzz_replay {
namespace {

// Committed seeds plus the in-code ones.
std::vector<Bytes> seedsOf(const std::string& target, std::vector<Bytes> extra) {
  std::vector<Bytes> seeds = corpusSeeds(target);
  EXPECT_FALSE(seeds.empty()) << target;
  seeds.insert(seeds.end(), extra.begin(), extra.end());
  return seeds;
}

void runOnce(void (*body)(const std::uint8_t*, std::size_t), const std::string& s) {
  body(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
}

TEST(CarmenLineFuzzReplayTest, SeedsMutationsAndRandomLinesRunClean) {
  core::Scan scan;
  scan.beam_count = 181;
  scan.range_min_m = 0.0;
  scan.range_max_m = 50.0;
  for (int i = 0; i < scan.beam_count; ++i) {
    scan.ranges_m[static_cast<std::size_t>(i)] = 0.5f + 0.25f * static_cast<float>(i % 40);
    scan.flags[static_cast<std::size_t>(i)] = (i % 17 == 0) ? core::kBeamInvalid : core::kBeamOk;
  }
  const std::vector<Bytes> seeds =
      seedsOf("carmen_line_fuzz",
              {toBytes(hal::formatFlaserLine(scan, {1.0, 2.0, 0.5}, {0.9, 2.1, 0.4}, 17.25)),
               toBytes(hal::formatCarmenOdomLine({3.0, -1.0, 2.0}, 0.3, -0.2, 18.5))});
  const int runs = replay(seeds, 3000, 2000, 300, true, 11, hal::fuzzCarmenLine);
  EXPECT_GT(runs, 20000);
}

// Regression (carmen_line_fuzz): a one-reading FLASER line gave an infinite angle increment
// (π / 0 by the odd-count rule).
TEST(CarmenLineFuzzReplayTest, SingleReadingFlaserHasFiniteIncrement) {
  const std::string line = "FLASER 1 1.0 1.5 2.0 2.5 0 0 0 0  nohost 7.5\r";
  hal::CarmenRecord record;
  ASSERT_TRUE(hal::parseCarmenLine(line, {}, &record).isOk());
  EXPECT_EQ(record.scan.beam_count, 1);
  EXPECT_TRUE(std::isfinite(record.scan.angle_increment_rad));
  runOnce(hal::fuzzCarmenLine, line);
}

// Regression (carmen_line_fuzz): a finite reading beyond float range became an infinite range.
TEST(CarmenLineFuzzReplayTest, ReadingBeyondFloatRangeIsRefused) {
  const std::string line = "FLASER 3 1.0 4e38 2.0 0 0 0 0 0 0 7.5 host 7.5";
  hal::CarmenRecord record;
  EXPECT_EQ(hal::parseCarmenLine(line, {}, &record).code(), core::StatusCode::kInvalidArgument);
  runOnce(hal::fuzzCarmenLine, line);
  runOnce(hal::fuzzCarmenLine, "FLASER 3 1.0 3e38 2.0 0 0 0 0 0 0 7.5 host 7.5");
}

TEST(RelationLineFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  const std::vector<Bytes> seeds =
      seedsOf("replay_relations_fuzz", {toBytes("FIXED 1 2 3 4 5 6 7 100\n")});
  EXPECT_GT(replay(seeds, 3000, 2000, 200, true, 21, tools::fuzzRelationLine), 10000);
}

TEST(BuilderOptionsFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  const std::vector<Bytes> seeds =
      seedsOf("replay_builder_config_fuzz", {toBytes(tools::printPoseGraphMapBuilderOptions({}))});
  EXPECT_GT(replay(seeds, 200, 200, 200, true, 22, tools::fuzzBuilderOptions), 700);
}

TEST(RosMapYamlFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  const std::vector<Bytes> seeds = seedsOf("files_ros_map_yaml_fuzz", {});
  EXPECT_GT(replay(seeds, 1500, 500, 200, true, 12, hal::fuzzRosMapYaml), 5000);
}

TEST(PgmFuzzReplayTest, SeedsMutationsAndRandomBytesRunClean) {
  hal::RasterImage image;
  image.width = 17;
  image.height = 9;
  for (int i = 0; i < image.width * image.height; ++i) {
    image.pixels.push_back(static_cast<std::uint8_t>(i * 37));
  }
  const core::Result<std::string> pgm = hal::encodePgm(image);
  ASSERT_TRUE(pgm.isOk());
  const std::vector<Bytes> seeds = seedsOf("files_pgm_fuzz", {toBytes(*pgm)});
  EXPECT_GT(replay(seeds, 3000, 2000, 200, false, 13, hal::fuzzPgm), 10000);
  EXPECT_GT(replay(seeds, 1000, 0, 0, true, 14, hal::fuzzPgm), 4000);
}

TEST(PngFuzzReplayTest, SeedsMutationsAndRandomBytesRunClean) {
  std::vector<Bytes> extra;
  for (int channels : {1, 2, 3, 4}) {
    hal::RasterImage image;
    image.width = 5;
    image.height = 3;
    image.channels = channels;
    for (int i = 0; i < 15 * channels; ++i) {
      image.pixels.push_back(static_cast<std::uint8_t>(i * 53));
    }
    const core::Result<std::string> png = hal::encodePng(image);
    ASSERT_TRUE(png.isOk());
    extra.push_back(toBytes("\x01" + *png));
  }
  const std::vector<Bytes> seeds = seedsOf("files_png_fuzz", extra);
  EXPECT_GT(replay(seeds, 400, 300, 200, false, 15, hal::fuzzPng), 3000);
}

TEST(LcmCheckedDecodeFuzzReplayTest, SeedsMutationsAndRandomBytesRunClean) {
  std::vector<Bytes> seeds = lcmSeeds();
  ASSERT_EQ(seeds.size(), static_cast<std::size_t>(hal::kFuzzLcmTypeCount));
  // Every seed decodes (the body asserts the round trip on success).
  for (const Bytes& seed : seeds) {
    runOnce(hal::fuzzCheckedDecode, std::string(seed.begin(), seed.end()));
  }
  const std::vector<Bytes> committed = corpusSeeds("lcm_checked_decode_fuzz");
  // The committed seeds are messages of the current schema (right hash, lengths and schema
  // version; some are refused later on purpose, e.g. a zero timeout): a schema change that
  // left them stale would leave the fuzzer stuck at the hash or version check.
  for (const Bytes& seed : committed) {
    const core::Status s = hal::fuzzSeedStatus(seed.data(), seed.size());
    EXPECT_TRUE(s.isOk() || (s.code() != core::StatusCode::kDataLoss &&
                             s.message().find("schema_version") == std::string::npos))
        << "stale committed seed: " << s.toString();
  }
  seeds.insert(seeds.end(), committed.begin(), committed.end());
  EXPECT_GT(replay(seeds, 800, 3000, 300, false, 16, hal::fuzzCheckedDecode), 10000);
  // Random bodies behind a correct hash.
  std::mt19937 rng(17);
  for (int i = 0; i < 3000; ++i) {
    Bytes input = randomBytes(&rng, 1 + rng() % 200);
    input[0] |= 0x80;
    hal::fuzzCheckedDecode(input.data(), input.size());
  }
}

TEST(ExchangeOnMessageFuzzReplayTest, SeedsMutationsAndRandomBytesRunClean) {
  // The in-code seeds reach the merge: a fresh robot accepts their batches and asks for the
  // versions the digest shows.
  {
    daemon::FuzzRobot robot = daemon::makeFuzzRobot(1000000);
    const deltamap::map_tiles_t batch = exchangeSeedBatch(3, 5, 2);
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(batch.getEncodedSize()));
    batch.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
    robot.exchange->onMessage(daemon::ExchangeChannel::kTiles, bytes.data(), bytes.size(), 1100000,
                              robot.mapper.get());
    EXPECT_EQ(robot.exchange->counters().batches_accepted, 1u);
    EXPECT_GT(robot.exchange->counters().cells_changed, 0u);
  }
  std::vector<Bytes> seeds = seedsOf("exchange_on_message_fuzz", {});
  for (const ExchangeSeed& s : exchangeSeeds()) seeds.push_back(s);
  EXPECT_GE(replay(seeds, 150, 150, 400, false, 19, daemon::fuzzExchangeOnMessage), 750);
  // Random bodies behind a correct hash on every channel.
  std::mt19937 rng(20);
  for (int i = 0; i < 300; ++i) {
    Bytes input = randomBytes(&rng, 4 + rng() % 300);
    input[0] = static_cast<std::uint8_t>(0x80 | (i % 4));
    input[1] = 0;
    input[2] = static_cast<std::uint8_t>(input.size() - 3);
    daemon::fuzzExchangeOnMessage(input.data(), input.size());
  }
}

TEST(DeltaMapperOptionsFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  const std::vector<Bytes> seeds =
      seedsOf("config_delta_mapper_fuzz", {toBytes(daemon::printDeltaMapperOptions({}))});
  EXPECT_GT(replay(seeds, 400, 300, 200, true, 18, daemon::fuzzDeltaMapperOptions), 1500);
}

// Regression (config_delta_mapper_fuzz): a key that is not a scalar (`{}: 1`) made the unknown
// key check throw YAML::TypedBadConversion out of readDeltaMapperOptions.
TEST(DeltaMapperOptionsFuzzReplayTest, NonScalarKeysAreRefused) {
  for (const std::string text : {"{}:\n", "[a, b]: 1\n", "grid: {{x: 1}: 2}\n"}) {
    core::DeltaMapperOptions options;
    const core::Status status = daemon::readDeltaMapperOptions(YAML::Load(text), "f", &options);
    EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument) << text;
    EXPECT_NE(status.message().find("not a plain name"), std::string::npos) << status.message();
    runOnce(daemon::fuzzDeltaMapperOptions, text);
  }
}

TEST(SnapshotFuzzReplayTest, SeedsMutationsAndRandomBytesRunClean) {
  // An in-code seed from the encoder itself, besides the committed ones.
  daemon::SnapshotHeader h;
  h.geometry = *core::GridGeometry::create({0, 0, 0}, 0.1, 5, 4);
  h.sequence = 3;
  h.pose_valid = true;
  std::vector<std::int16_t> log_odds(20, 120);
  std::vector<double> stamps(20, 0.7);
  Bytes encoded(daemon::snapshotBytes(20));
  daemon::encodeSnapshot(h, log_odds.data(), stamps.data(), 0.0, encoded.data());
  const std::vector<Bytes> seeds = seedsOf("persistence_snapshot_fuzz", {encoded});
  for (const Bytes& seed : seeds) {  // every seed is a valid snapshot
    daemon::SnapshotHeader out;
    EXPECT_TRUE(daemon::decodeSnapshotHeader(seed.data(), seed.size(), 1 << 16, &out).isOk());
  }
  EXPECT_GT(replay(seeds, 3000, 500, 600, false, 23, daemon::fuzzSnapshotDecode), 9000);
}

TEST(DaemonConfigFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  daemon::DaemonConfig config;
  config.map_file = "map.yaml";
  daemon::DaemonConfig coverage = config;  // motion.policy coverage with a three-robot team
  coverage.robot_id = 2;
  coverage.exchange.robot_id = 2;
  coverage.motion.policy = daemon::MotionPolicy::kCoverage;
  coverage.motion.coverage.auction.team_ids = {1, 2, 3};
  const std::vector<Bytes> seeds = seedsOf(
      "app_config_fuzz",
      {toBytes(daemon::printDaemonConfig(config)), toBytes(daemon::printDaemonConfig(coverage))});
  EXPECT_GT(replay(seeds, 300, 200, 200, true, 29, daemon::fuzzDaemonConfig), 1000);
}

TEST(LayoutFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  const std::vector<Bytes> seeds = seedsOf("world_layout_fuzz", {});
  EXPECT_GT(replay(seeds, 1500, 500, 200, true, 19, sim::fuzzLayout), 4000);
}

// The layout generator builds and checks a whole world per input (about 0.3 s), so a few
// random parameter sets after the committed seeds.
TEST(LayoutGeneratorFuzzReplayTest, SeedsAndRandomParametersRunClean) {
  const std::vector<Bytes> seeds = seedsOf("world_generator_fuzz", {});
  int generated = 0;
  for (const Bytes& s : seeds) generated += sim::fuzzLayoutGenerator(s.data(), s.size()) ? 1 : 0;
  EXPECT_EQ(generated, static_cast<int>(seeds.size()));  // the seeds are in band
  std::mt19937 rng(23);
  for (int k = 0; k < 6; ++k) {
    Bytes b = randomBytes(&rng, 24);
    b[8] = static_cast<std::uint8_t>(b[8] % 120);  // keep the buildings of the replay small
    b[9] = static_cast<std::uint8_t>(b[9] % 100);
    sim::fuzzLayoutGenerator(b.data(), b.size());
  }
  // Truncated input: every option from the zero bytes (depth 0: refused).
  EXPECT_FALSE(sim::fuzzLayoutGenerator(nullptr, 0));
}

// Regression (world_layout_fuzz): a block of absurdly many slots validated, then expandSlots
// cast an infinite count to int (1e300 m block of 1e-300 m slots) or tried to allocate 1e12
// slots (1 km block of 1 mm slots).
TEST(LayoutFuzzReplayTest, BlocksOfTooManySlotsAreRefused) {
  for (const std::string text :
       {"blocks:\n  - {rect: [0, 0, 1e300, 1e300], slot_m: [1e-300, 1e-300]}\n",
        "blocks:\n  - {rect: [0, 0, 1000, 1000], slot_m: [0.001, 0.001]}\n",
        "blocks:\n  - {rect: [0, 0, 1e308, 1], slot_m: [1, 1], gap_m: 1e308}\n"}) {
    const core::Result<sim::Layout> layout = sim::parseLayout(YAML::Load(text), "");
    ASSERT_FALSE(layout.isOk()) << text;
    EXPECT_NE(layout.status().message().find("slots"), std::string::npos) << text;
    runOnce(sim::fuzzLayout, text);
  }
  // The paper's world and a large but sane one still parse.
  runOnce(sim::fuzzLayout, "blocks:\n  - {rect: [0, 0, 500, 500], slot_m: [1, 1]}\n");
  EXPECT_TRUE(
      sim::parseLayout(YAML::Load("blocks:\n  - {rect: [0, 0, 500, 500], slot_m: [1, 1]}"), "")
          .isOk());
}

}  // namespace
}  // namespace deltamap::fuzz_replay
