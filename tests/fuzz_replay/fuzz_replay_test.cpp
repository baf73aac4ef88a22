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
#include "tests/fuzz/carmen_line_fuzz_body.h"
#include "tests/fuzz/config_delta_mapper_fuzz_body.h"
#include "tests/fuzz/files_fuzz_body.h"
#include "tests/fuzz/lcm_checked_decode_fuzz_body.h"
#include "tests/fuzz/replay_builder_config_fuzz_body.h"
#include "tests/fuzz/replay_relations_fuzz_body.h"
#include "tests/fuzz/world_layout_fuzz_body.h"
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

TEST(LayoutFuzzReplayTest, SeedsMutationsAndRandomTextRunClean) {
  const std::vector<Bytes> seeds = seedsOf("world_layout_fuzz", {});
  EXPECT_GT(replay(seeds, 1500, 500, 200, true, 19, sim::fuzzLayout), 4000);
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
