#include "hal/files/ros_map.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "hal/files/pgm_codec.h"
#include "hal/files/png_codec.h"
#include "tests/hal/files/temp_dir.h"

namespace deltamap::hal {
namespace {

const std::string kMapsDir = std::string(DELTAMAP_SHARED_DIR) + "/data/maps";

std::string p5(int w, int h, const std::vector<int>& pixels) {
  std::string s = "P5\n# test\n" + std::to_string(w) + " " + std::to_string(h) + "\n255\n";
  for (int p : pixels) s += static_cast<char>(p);
  return s;
}

std::string yaml(const std::string& image, const std::string& extra = "",
                 const std::string& origin = "[1.5, -2.0, 0.25]") {
  return "image: " + image + "\nresolution: 0.1\norigin: " + origin +
         "\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n" + extra;
}

// Loads a map and expects failure with a one-line message mentioning `needle`.
core::Status expectLoadError(const std::string& yaml_path, const std::string& needle,
                             std::int64_t max_cells = core::GridGeometry::kDefaultMaxCells) {
  core::Result<core::ProbabilityGrid> map = loadRosMap(yaml_path, max_cells);
  EXPECT_FALSE(map.isOk()) << yaml_path;
  if (map.isOk()) return core::Status::ok();
  const std::string& m = map.status().message();
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  EXPECT_NE(m.find(needle), std::string::npos) << "message: " << m << "\nexpected: " << needle;
  return map.status();
}

core::ProbabilityGrid makeGrid(int w, int h, double res, core::Pose2 origin) {
  core::ProbabilityGrid g;
  g.geometry = *core::GridGeometry::create(origin, res, w, h);
  g.cells.assign(static_cast<std::size_t>(w) * h, -1);
  return g;
}

void expectIdentical(const core::ProbabilityGrid& a, const core::ProbabilityGrid& b) {
  EXPECT_EQ(a.geometry.width(), b.geometry.width());
  EXPECT_EQ(a.geometry.height(), b.geometry.height());
  EXPECT_EQ(a.geometry.resolution(), b.geometry.resolution());
  EXPECT_EQ(a.geometry.origin().x_m, b.geometry.origin().x_m);
  EXPECT_EQ(a.geometry.origin().y_m, b.geometry.origin().y_m);
  EXPECT_EQ(a.geometry.origin().theta_rad, b.geometry.origin().theta_rad);
  ASSERT_EQ(a.cells.size(), b.cells.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a.cells.size(); ++i) differing += a.cells[i] != b.cells[i];
  EXPECT_EQ(differing, 0u);
}

TEST(RosMapTest, LoadsTrinaryAndFlipsRows) {
  TempDir dir;
  // Top image row: black, white, unknown grey; bottom row: white, black, mid grey.
  dir.write("m.pgm", p5(3, 2, {0, 254, 205, 255, 0, 128}));
  const std::string y = dir.write("m.yaml", yaml("m.pgm"));
  core::Result<core::ProbabilityGrid> map = loadRosMap(y);
  ASSERT_TRUE(map.isOk()) << map.status().toString();
  EXPECT_EQ(map->geometry.width(), 3);
  EXPECT_EQ(map->geometry.height(), 2);
  EXPECT_DOUBLE_EQ(map->geometry.resolution(), 0.1);
  EXPECT_DOUBLE_EQ(map->geometry.origin().x_m, 1.5);
  EXPECT_DOUBLE_EQ(map->geometry.origin().y_m, -2.0);
  EXPECT_DOUBLE_EQ(map->geometry.origin().theta_rad, 0.25);
  // Grid row 0 is the image's bottom row.
  const std::vector<std::int8_t> expected = {0, 100, -1, 100, 0, -1};
  EXPECT_EQ(map->cells, expected);
}

TEST(RosMapTest, TrinaryThresholdsAreStrict) {
  TempDir dir;
  // p = (255 - v) / 255: v = 89 gives p = 0.65098 > 0.65 (occupied), v = 90 gives 0.647;
  // v = 206 gives 0.1922 < 0.196 (free), v = 205 gives 0.19608 (unknown).
  dir.write("m.pgm", p5(4, 1, {89, 90, 205, 206}));
  core::Result<core::ProbabilityGrid> map = loadRosMap(dir.write("m.yaml", yaml("m.pgm")));
  ASSERT_TRUE(map.isOk()) << map.status().toString();
  const std::vector<std::int8_t> expected = {100, -1, -1, 0};
  EXPECT_EQ(map->cells, expected);
}

TEST(RosMapTest, NegateSwapsBlackAndWhite) {
  TempDir dir;
  dir.write("m.pgm", p5(3, 1, {0, 255, 205}));
  core::Result<core::ProbabilityGrid> map =
      loadRosMap(dir.write("m.yaml",
                           "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 1\n"
                           "occupied_thresh: 0.65\nfree_thresh: 0.196\n"));
  ASSERT_TRUE(map.isOk()) << map.status().toString();
  // Negated: 0 → 255 (free), 255 → 0 (occupied), 205 → 50 (p = 0.804, occupied).
  const std::vector<std::int8_t> expected = {0, 100, 100};
  EXPECT_EQ(map->cells, expected);
  core::Result<RosMapMetadata> meta = loadRosMapMetadata(dir.file("m.yaml"));
  ASSERT_TRUE(meta.isOk());
  EXPECT_TRUE(meta->negate);
  EXPECT_EQ(meta->mode, RosMapMode::kTrinary);
}

TEST(RosMapTest, ScaleModeInterpolatesBetweenThresholds) {
  TempDir dir;
  dir.write("m.pgm", p5(4, 1, {0, 254, 128, 205}));
  core::Result<core::ProbabilityGrid> map =
      loadRosMap(dir.write("m.yaml", yaml("m.pgm", "mode: scale\n")));
  ASSERT_TRUE(map.isOk()) << map.status().toString();
  // 128: p = 127/255 = 0.49804, ratio = (0.49804 - 0.196) / 0.454 = 0.66528, 99 * ratio = 65.86.
  // 205: p = 0.19608, ratio = 0.00017, 99 * ratio = 0.017 → 0.
  const std::vector<std::int8_t> expected = {100, 0, 66, 0};
  EXPECT_EQ(map->cells, expected);
}

TEST(RosMapTest, RawModeKeepsGreyValues) {
  TempDir dir;
  dir.write("m.pgm", p5(4, 1, {0, 42, 100, 200}));
  core::Result<core::ProbabilityGrid> map =
      loadRosMap(dir.write("m.yaml", yaml("m.pgm", "mode: raw\n")));
  ASSERT_TRUE(map.isOk()) << map.status().toString();
  const std::vector<std::int8_t> expected = {0, 42, 100, -1};
  EXPECT_EQ(map->cells, expected);
}

TEST(RosMapTest, AsciiPgmLoadsLikeBinary) {
  TempDir dir;
  dir.write("a.pgm", "P2\n# ascii\n3 2\n255\n0 254 205\n255 0 128\n");
  dir.write("b.pgm", p5(3, 2, {0, 254, 205, 255, 0, 128}));
  core::Result<core::ProbabilityGrid> a = loadRosMap(dir.write("a.yaml", yaml("a.pgm")));
  core::Result<core::ProbabilityGrid> b = loadRosMap(dir.write("b.yaml", yaml("b.pgm")));
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  ASSERT_TRUE(b.isOk()) << b.status().toString();
  EXPECT_EQ(a->cells, b->cells);
}

TEST(RosMapTest, ResolvesImagePathsAgainstTheYamlFolder) {
  TempDir dir;
  ASSERT_EQ(mkdir(dir.file("sub").c_str(), 0755), 0);
  ASSERT_EQ(mkdir(dir.file("img").c_str(), 0755), 0);
  dir.write("img/m.pgm", p5(1, 1, {0}));
  // Relative to the YAML's folder, not to the working directory.
  core::Result<core::ProbabilityGrid> rel =
      loadRosMap(dir.write("sub/r.yaml", yaml("../img/m.pgm")));
  ASSERT_TRUE(rel.isOk()) << rel.status().toString();
  core::Result<RosMapMetadata> meta = loadRosMapMetadata(dir.file("sub/r.yaml"));
  ASSERT_TRUE(meta.isOk());
  EXPECT_EQ(meta->image, dir.file("sub") + "/../img/m.pgm");
  // Absolute paths are kept.
  core::Result<core::ProbabilityGrid> abs =
      loadRosMap(dir.write("sub/a.yaml", yaml(dir.file("img/m.pgm"))));
  ASSERT_TRUE(abs.isOk()) << abs.status().toString();
  EXPECT_EQ(abs->cells[0], 100);
}

TEST(RosMapTest, ReadsNegateAsBoolAndModeNames) {
  TempDir dir;
  core::Result<RosMapMetadata> meta = parseRosMapMetadata(
      "image: x.pgm\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: true\noccupied_thresh: 0.9\n"
      "free_thresh: 0.1\nmode: raw\n",
      "x.yaml");
  ASSERT_TRUE(meta.isOk()) << meta.status().toString();
  EXPECT_TRUE(meta->negate);
  EXPECT_EQ(meta->mode, RosMapMode::kRaw);
  EXPECT_EQ(meta->image, "x.pgm");
  EXPECT_DOUBLE_EQ(meta->occupied_thresh, 0.9);
  for (RosMapMode m : {RosMapMode::kTrinary, RosMapMode::kScale, RosMapMode::kRaw}) {
    core::Result<RosMapMode> parsed = parseRosMapMode(rosMapModeName(m));
    ASSERT_TRUE(parsed.isOk());
    EXPECT_EQ(*parsed, m);
  }
  EXPECT_FALSE(parseRosMapMode("binary").isOk());
}

TEST(RosMapTest, TrinaryRoundTripIsIdentical) {
  TempDir dir;
  core::ProbabilityGrid map = makeGrid(37, 23, 0.03, {-3.25, 7.125, 0.3});
  std::mt19937 rng(7);
  const std::int8_t values[3] = {-1, 0, 100};
  for (auto& c : map.cells) c = values[rng() % 3];
  ASSERT_TRUE(saveRosMap(dir.file("t.yaml"), map).isOk());
  core::Result<RosMapMetadata> meta = loadRosMapMetadata(dir.file("t.yaml"));
  ASSERT_TRUE(meta.isOk()) << meta.status().toString();
  EXPECT_EQ(meta->image, dir.file("t.pgm"));
  EXPECT_EQ(meta->mode, RosMapMode::kTrinary);
  EXPECT_NE(readAll(dir.file("t.yaml")).find("image: t.pgm\n"), std::string::npos);
  core::Result<core::ProbabilityGrid> back = loadRosMap(dir.file("t.yaml"));
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  expectIdentical(map, *back);
}

TEST(RosMapTest, TrinarySaveFollowsMapSaverThresholds) {
  TempDir dir;
  core::ProbabilityGrid map = makeGrid(6, 1, 0.05, {});
  map.cells = {-1, 0, 25, 26, 64, 65};
  ASSERT_TRUE(saveRosMap(dir.file("t.yaml"), map).isOk());
  core::Result<RasterImage> image = decodePgm(readAll(dir.file("t.pgm")), 100);
  ASSERT_TRUE(image.isOk());
  const std::vector<std::uint8_t> expected = {205, 254, 254, 205, 205, 0};
  EXPECT_EQ(image->pixels, expected);
}

TEST(RosMapTest, ScaleRoundTripIsIdenticalWithoutUnknownCells) {
  TempDir dir;
  core::ProbabilityGrid map = makeGrid(101, 3, 0.05, {0.5, 0.25, -1.0});
  for (std::size_t i = 0; i < map.cells.size(); ++i)
    map.cells[i] = static_cast<std::int8_t>(i % 101);
  ASSERT_TRUE(saveRosMap(dir.file("s.yaml"), map, RosMapMode::kScale).isOk());
  core::Result<RosMapMetadata> meta = loadRosMapMetadata(dir.file("s.yaml"));
  ASSERT_TRUE(meta.isOk()) << meta.status().toString();
  EXPECT_EQ(meta->mode, RosMapMode::kScale);
  EXPECT_EQ(meta->image, dir.file("s.pgm"));
  core::Result<core::ProbabilityGrid> back = loadRosMap(dir.file("s.yaml"));
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  expectIdentical(map, *back);
}

TEST(RosMapTest, ScaleRoundTripIsIdenticalWithUnknownCells) {
  TempDir dir;
  core::ProbabilityGrid map = makeGrid(40, 31, 0.1, {2.0, -3.0, 0.0});
  std::mt19937 rng(11);
  for (auto& c : map.cells) c = static_cast<std::int8_t>(static_cast<int>(rng() % 102) - 1);
  ASSERT_TRUE(saveRosMap(dir.file("s.yaml"), map, RosMapMode::kScale).isOk());
  core::Result<RosMapMetadata> meta = loadRosMapMetadata(dir.file("s.yaml"));
  ASSERT_TRUE(meta.isOk()) << meta.status().toString();
  EXPECT_EQ(meta->image, dir.file("s.png"));  // a PGM cannot carry "unknown" in scale mode
  EXPECT_TRUE(looksLikePng(readAll(dir.file("s.png"))));
  core::Result<core::ProbabilityGrid> back = loadRosMap(dir.file("s.yaml"));
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  expectIdentical(map, *back);
}

TEST(RosMapTest, RawRoundTripIsIdentical) {
  TempDir dir;
  core::ProbabilityGrid map = makeGrid(13, 11, 0.07, {1, 2, -0.5});
  std::mt19937 rng(3);
  for (auto& c : map.cells) c = static_cast<std::int8_t>(static_cast<int>(rng() % 102) - 1);
  ASSERT_TRUE(saveRosMap(dir.file("r.yaml"), map, RosMapMode::kRaw).isOk());
  core::Result<core::ProbabilityGrid> back = loadRosMap(dir.file("r.yaml"));
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  expectIdentical(map, *back);
}

TEST(RosMapTest, SaveRefusesBadMapsAndLeavesNoFiles) {
  TempDir dir;
  core::ProbabilityGrid map = makeGrid(4, 4, 0.05, {});
  map.cells[5] = 101;
  core::Status s = saveRosMap(dir.file("bad.yaml"), map);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("bad.yaml"), std::string::npos) << s.message();
  map.cells[5] = 0;
  map.cells.pop_back();
  EXPECT_FALSE(saveRosMap(dir.file("bad.yaml"), map).isOk());
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  map.cells.push_back(0);
  core::Status missing_dir = saveRosMap(dir.file("nope/m.yaml"), map);
  EXPECT_FALSE(missing_dir.isOk());
  EXPECT_NE(missing_dir.message().find("nope/m.pgm"), std::string::npos) << missing_dir.message();
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// ---- Bad files: one-line error naming the file, nothing returned. ----

TEST(RosMapErrorTest, MissingKeys) {
  TempDir dir;
  dir.write("m.pgm", p5(1, 1, {0}));
  const std::vector<std::string> keys = {"image",  "resolution",      "origin",
                                         "negate", "occupied_thresh", "free_thresh"};
  for (const std::string& key : keys) {
    std::string text;
    for (const std::string& line :
         {std::string("image: m.pgm"), std::string("resolution: 0.1"),
          std::string("origin: [0, 0, 0]"), std::string("negate: 0"),
          std::string("occupied_thresh: 0.65"), std::string("free_thresh: 0.196")}) {
      if (line.rfind(key + ":", 0) != 0) text += line + "\n";
    }
    const std::string y = dir.write("missing_" + key + ".yaml", text);
    core::Status s = expectLoadError(y, "missing key '" + key + "'");
    EXPECT_NE(s.message().find(y), std::string::npos) << s.message();
    EXPECT_EQ(s.code(), core::StatusCode::kInvalidArgument);
  }
}

TEST(RosMapErrorTest, MalformedYaml) {
  TempDir dir;
  dir.write("m.pgm", p5(1, 1, {0}));
  expectLoadError(dir.write("a.yaml", "image: [unclosed\n"), "YAML syntax error at line");
  expectLoadError(dir.write("b.yaml", "- just\n- a list\n"), "not a YAML mapping");
  expectLoadError(dir.write("c.yaml", yaml("m.pgm", "", "[0, 0]")), "'origin' must be a list");
  expectLoadError(dir.write("d.yaml", yaml("m.pgm", "", "{x: 1}")), "'origin' must be a list");
  expectLoadError(dir.write("e.yaml", yaml("m.pgm", "mode: fancy\n")), "unknown map mode 'fancy'");
  expectLoadError(dir.write("f.yaml",
                            "image: m.pgm\nresolution: abc\norigin: [0, 0, 0]\n"
                            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"),
                  "'resolution' is not a number: 'abc'");
  expectLoadError(dir.write("g.yaml",
                            "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
                            "negate: maybe\noccupied_thresh: 0.65\nfree_thresh: 0.2\n"),
                  "'negate' must be");
  expectLoadError(dir.write("h.yaml",
                            "image: ''\nresolution: 0.1\norigin: [0, 0, 0]\n"
                            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n"),
                  "'image' is empty");
}

TEST(RosMapErrorTest, NonFiniteResolutionAndOrigin) {
  TempDir dir;
  dir.write("m.pgm", p5(1, 1, {0}));
  for (const std::string value : {".nan", ".inf", "-.inf"}) {
    const std::string y = dir.write("r.yaml", "image: m.pgm\nresolution: " + value +
                                                  "\norigin: [0, 0, 0]\nnegate: 0\n"
                                                  "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
    expectLoadError(y, "'resolution' is not finite");
    expectLoadError(dir.write("o.yaml", yaml("m.pgm", "", "[0, " + value + ", 0]")),
                    "'origin' element 1 is not finite");
  }
  expectLoadError(dir.write("z.yaml",
                            "image: m.pgm\nresolution: 0\norigin: [0, 0, 0]\n"
                            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"),
                  "'resolution' must be positive");
  expectLoadError(dir.write("n.yaml",
                            "image: m.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n"
                            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"),
                  "'resolution' must be positive");
  expectLoadError(dir.write("y.yaml", yaml("m.pgm", "", "[0, 0, .nan]")),
                  "'origin' element 2 is not finite");
}

TEST(RosMapErrorTest, ThresholdsOutOfOrder) {
  TempDir dir;
  dir.write("m.pgm", p5(1, 1, {0}));
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"0.3", "0.6"}, {"0.5", "0.5"}, {"1.2", "0.1"}, {"0.6", "-0.1"}, {".nan", "0.1"}};
  for (const auto& [occ, free] : bad) {
    const std::string y = dir.write("t.yaml",
                                    "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
                                    "negate: 0\noccupied_thresh: " +
                                        occ + "\nfree_thresh: " + free + "\n");
    core::Result<core::ProbabilityGrid> map = loadRosMap(y);
    ASSERT_FALSE(map.isOk()) << occ << " " << free;
    EXPECT_NE(map.status().message().find(y), std::string::npos);
  }
  expectLoadError(dir.write("u.yaml",
                            "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
                            "negate: 0\noccupied_thresh: 0.3\nfree_thresh: 0.6\n"),
                  "thresholds out of order");
}

TEST(RosMapErrorTest, WrongPgmMagic) {
  TempDir dir;
  const std::string img = dir.write("m.pgm", "P6\n1 1\n255\nabc");
  core::Status s = expectLoadError(dir.write("m.yaml", yaml("m.pgm")), "magic 'P6'");
  EXPECT_NE(s.message().find(img), std::string::npos) << s.message();
  dir.write("b.pgm", "BM\x01\x02\x03");
  expectLoadError(dir.write("b.yaml", yaml("b.pgm")), "not a PGM file");
}

TEST(RosMapErrorTest, HeaderDisagreesWithByteCount) {
  TempDir dir;
  const std::string img = dir.write("m.pgm", p5(4, 3, std::vector<int>(11, 0)));
  core::Status s = expectLoadError(dir.write("m.yaml", yaml("m.pgm")), "PGM header says 4x3");
  EXPECT_NE(s.message().find(img), std::string::npos);
  EXPECT_EQ(s.code(), core::StatusCode::kDataLoss);
  dir.write("l.pgm", p5(4, 3, std::vector<int>(13, 0)));
  expectLoadError(dir.write("l.yaml", yaml("l.pgm")), "13 bytes follow the header");
  dir.write("a.pgm", "P2 2 2 255 0    0    0   \n");
  expectLoadError(dir.write("a.yaml", yaml("a.pgm")), "(4 values) but the file holds only 3");
  dir.write("b.pgm", "P2 2 2 255 0 0 0");
  expectLoadError(dir.write("b.yaml", yaml("b.pgm")), "(4 values) but only 5 bytes follow");
}

TEST(RosMapErrorTest, SizeOverTheLimit) {
  TempDir dir;
  dir.write("m.pgm", p5(10, 10, std::vector<int>(100, 254)));
  const std::string y = dir.write("m.yaml", yaml("m.pgm"));
  core::Status s = expectLoadError(y, "exceeds the limit of 99 cells", 99);
  EXPECT_EQ(s.code(), core::StatusCode::kOutOfRange);
  EXPECT_TRUE(loadRosMap(y, 100).isOk());
  // A header claiming a huge image is refused from the header alone.
  dir.write("h.pgm", "P5\n200000 200000\n255\n");
  expectLoadError(dir.write("h.yaml", yaml("h.pgm")), "exceeds the limit");
  // Same for PNG.
  RasterImage image;
  image.width = 20;
  image.height = 10;
  image.pixels.assign(200, 254);
  dir.write("p.png", *encodePng(image));
  const std::string py = dir.write("p.yaml", yaml("p.png"));
  expectLoadError(py, "exceeds the limit of 199 cells", 199);
  EXPECT_TRUE(loadRosMap(py, 200).isOk());
}

TEST(RosMapErrorTest, UnreadableFiles) {
  TempDir dir;
  core::Status s = expectLoadError(dir.file("absent.yaml"), "absent.yaml: cannot open");
  EXPECT_EQ(s.code(), core::StatusCode::kNotFound);
  ASSERT_EQ(mkdir(dir.file("folder.yaml").c_str(), 0755), 0);
  expectLoadError(dir.file("folder.yaml"), "folder.yaml: not a regular file");
  EXPECT_FALSE(loadRosMapMetadata(dir.file("absent.yaml")).isOk());
}

TEST(RosMapErrorTest, ImageMissing) {
  TempDir dir;
  const std::string y = dir.write("m.yaml", yaml("gone.pgm"));
  core::Status s = expectLoadError(y, dir.file("gone.pgm") + ": cannot open");
  EXPECT_NE(s.message().find(y), std::string::npos) << s.message();
  EXPECT_EQ(s.code(), core::StatusCode::kNotFound);
  // The YAML alone still parses.
  EXPECT_TRUE(loadRosMapMetadata(y).isOk());
}

TEST(RosMapErrorTest, CorruptPng) {
  TempDir dir;
  RasterImage image;
  image.width = 8;
  image.height = 8;
  image.pixels.assign(64, 100);
  std::string png = *encodePng(image);
  png.resize(png.size() - 20);  // cut off the IEND and part of the data
  for (std::size_t i = 41; i < png.size(); ++i) png[i] = static_cast<char>(png[i] ^ 0x5a);
  dir.write("c.png", png);
  expectLoadError(dir.write("c.yaml", yaml("c.png")), "c.png: PNG");
  dir.write("t.png", png.substr(0, 20));
  expectLoadError(dir.write("t.yaml", yaml("t.png")), "t.png: PNG is truncated");
}

TEST(RosMapErrorTest, MutatedYamlNeverCrashesAndErrorsStayOneLine) {
  const std::string original =
      "image: m.pgm\nresolution: 0.05\norigin: [-1.5, 2.0, 0.1]\nnegate: 0\n"
      "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: scale\n";
  const std::string alphabet = "[]{}:,-#'\"\n .0123456789abcnx&*!|>%@`";
  std::mt19937 rng(99);
  int parsed = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string text = original;
    const int edits = 1 + static_cast<int>(rng() % 3);
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = rng() % text.size();
      if (rng() % 2) {
        text[at] = alphabet[rng() % alphabet.size()];
      } else {
        text.erase(at, 1);
      }
      if (text.empty()) text = "x";
    }
    core::Result<RosMapMetadata> meta = parseRosMapMetadata(text, "fuzz.yaml");
    if (meta.isOk()) {
      ++parsed;
      ASSERT_TRUE(std::isfinite(meta->resolution) && meta->resolution > 0.0);
      ASSERT_TRUE(meta->origin.isFinite());
      ASSERT_TRUE(meta->free_thresh >= 0.0 && meta->free_thresh < meta->occupied_thresh &&
                  meta->occupied_thresh <= 1.0);
      ASSERT_FALSE(meta->image.empty());
    } else {
      const std::string& m = meta.status().message();
      ASSERT_EQ(m.rfind("fuzz.yaml: ", 0), 0u) << m;
      ASSERT_EQ(m.find('\n'), std::string::npos) << m;
    }
  }
  EXPECT_GT(parsed, 0);
}

// ---- The real maps in shared/data. ----

struct RealMap {
  std::string yaml;
  int width;
  int height;
  double resolution;
  double origin_x;
  double origin_y;
};

class RealMapTest : public ::testing::TestWithParam<RealMap> {};

TEST_P(RealMapTest, LoadsSavesAndReloadsIdentically) {
  const RealMap& r = GetParam();
  core::Result<core::ProbabilityGrid> map = loadRosMap(kMapsDir + "/" + r.yaml);
  ASSERT_TRUE(map.isOk()) << map.status().toString();
  EXPECT_EQ(map->geometry.width(), r.width);
  EXPECT_EQ(map->geometry.height(), r.height);
  EXPECT_DOUBLE_EQ(map->geometry.resolution(), r.resolution);
  EXPECT_DOUBLE_EQ(map->geometry.origin().x_m, r.origin_x);
  EXPECT_DOUBLE_EQ(map->geometry.origin().y_m, r.origin_y);
  std::int64_t counts[3] = {0, 0, 0};  // unknown, free, occupied
  for (std::int8_t c : map->cells) {
    ASSERT_TRUE(c == -1 || c == 0 || c == 100) << int(c);
    ++counts[c < 0 ? 0 : c == 0 ? 1 : 2];
  }
  EXPECT_GT(counts[0], 0);
  EXPECT_GT(counts[1], 0);
  EXPECT_GT(counts[2], 0);

  TempDir dir;
  for (RosMapMode mode : {RosMapMode::kTrinary, RosMapMode::kScale}) {
    const std::string out = dir.file(std::string("copy_") + rosMapModeName(mode) + ".yaml");
    ASSERT_TRUE(saveRosMap(out, *map, mode).isOk());
    core::Result<core::ProbabilityGrid> back = loadRosMap(out);
    ASSERT_TRUE(back.isOk()) << back.status().toString();
    expectIdentical(*map, *back);
  }
}

INSTANTIATE_TEST_SUITE_P(SharedMaps, RealMapTest,
                         ::testing::Values(RealMap{"aws-small-warehouse-002/map.yaml", 1536, 1504,
                                                   0.02, -10.0, -20.24},
                                           RealMap{"willow-full-0.05/willow-full-0.05.yaml", 1165,
                                                   945, 0.05, 0.0, 0.0}));

TEST(RealMapPixelTest, WarehouseImageSurvivesTrinaryRoundTripByteForByte) {
  // The warehouse image has map_saver's three grey levels, so re-saving reproduces its pixels.
  const std::string pgm = kMapsDir + "/aws-small-warehouse-002/map.pgm";
  core::Result<RasterImage> original = decodePgm(readAll(pgm), 1 << 24);
  ASSERT_TRUE(original.isOk()) << original.status().toString();
  core::Result<core::ProbabilityGrid> map =
      loadRosMap(kMapsDir + "/aws-small-warehouse-002/map.yaml");
  ASSERT_TRUE(map.isOk());
  TempDir dir;
  ASSERT_TRUE(saveRosMap(dir.file("w.yaml"), *map).isOk());
  core::Result<RasterImage> saved = decodePgm(readAll(dir.file("w.pgm")), 1 << 24);
  ASSERT_TRUE(saved.isOk());
  EXPECT_EQ(saved->pixels, original->pixels);
}

}  // namespace
}  // namespace deltamap::hal
