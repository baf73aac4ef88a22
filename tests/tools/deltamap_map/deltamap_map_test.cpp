#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>

#include "hal/files/png_codec.h"
#include "hal/files/ros_map.h"

namespace {

const std::string kBinary = std::string(DELTAMAP_BINARY_DIR) + "/bin/deltamap-map";
// The shared data folder: $DELTAMAP_SHARED_DIR when set (a worktree away from it), else the
// one beside the source tree.
std::string sharedDir() {
  const char* env = std::getenv("DELTAMAP_SHARED_DIR");
  return env != nullptr ? env : DELTAMAP_SHARED_DIR;
}
const std::string kMaps = sharedDir() + "/data/maps";
const std::string kWarehouse = kMaps + "/aws-small-warehouse-002/map.yaml";
const std::string kWillow = kMaps + "/willow-full-0.05/willow-full-0.05.yaml";

struct ToolRun {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "deltamap_map_XXXXXX").string();
    path_ = mkdtemp(pattern.data()) ? pattern : std::string();
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Runs deltamap-map with arguments (already shell-quoted), capturing stdout and stderr.
ToolRun run(const TempDir& dir, const std::string& args) {
  const std::string out = dir.file("stdout.txt"), err = dir.file("stderr.txt");
  const std::string command = "'" + kBinary + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(command.c_str());
  ToolRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = readAll(out);
  r.err = readAll(err);
  return r;
}

std::string q(const std::string& s) { return "'" + s + "'"; }

int lineCount(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// A side x side crop of `src` seen through T_src_b (B world -> src world, nearest neighbour).
deltamap::core::ProbabilityGrid crop(const deltamap::core::ProbabilityGrid& src,
                                     const deltamap::core::Pose2& T_src_b, int side) {
  deltamap::core::ProbabilityGrid out;
  out.geometry =
      deltamap::core::GridGeometry::create({}, src.geometry.resolution(), side, side).value();
  out.cells.assign(static_cast<std::size_t>(side) * side, -1);
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      double wx, wy, sx, sy;
      out.geometry.cellCenter({x, y}, &wx, &wy);
      T_src_b.transformPoint(wx, wy, &sx, &sy);
      const deltamap::core::CellIndex c = src.geometry.worldToCell(sx, sy);
      if (!src.geometry.contains(c)) continue;
      out.cells[static_cast<std::size_t>(y) * side + x] =
          src.cells[static_cast<std::size_t>(src.geometry.linear(c))];
    }
  }
  return out;
}

double jsonNumber(const std::string& text, const std::string& key) {
  const std::size_t at = text.find("\"" + key + "\": ");
  return at == std::string::npos ? std::nan("") : std::stod(text.substr(at + key.size() + 4));
}

TEST(DeltamapMapToolTest, AlignJsonReportsTheDecisionAndItsEvidence) {
  TempDir dir;
  auto willow = deltamap::hal::loadRosMap(kWillow);
  ASSERT_TRUE(willow.isOk()) << willow.status().toString();
  // B: a 15 m square of the office, rotated by 20 degrees, in a frame of its own.
  const deltamap::core::Pose2 truth =
      deltamap::core::Pose2{30.0, 24.0, 0.349}.compose(deltamap::core::Pose2{-7.5, -7.5, 0.0});
  ASSERT_TRUE(deltamap::hal::saveRosMap(dir.file("b.yaml"), crop(*willow, truth, 300)).isOk());
  const ToolRun r = run(dir, "align --json " + q(kWillow) + " " + q(dir.file("b.yaml")));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_EQ(lineCount(r.out), 1);
  EXPECT_NE(r.out.find("\"accepted\": true"), std::string::npos) << r.out;
  // The transform, at the crop's centre.
  const deltamap::core::Pose2 found{jsonNumber(r.out, "x_m"), jsonNumber(r.out, "y_m"),
                                    jsonNumber(r.out, "theta_rad")};
  double fx, fy, tx, ty;
  found.transformPoint(7.5, 7.5, &fx, &fy);
  truth.transformPoint(7.5, 7.5, &tx, &ty);
  EXPECT_LT(std::hypot(fx - tx, fy - ty), 0.1) << r.out;
  EXPECT_LT(std::abs(found.theta_rad - truth.theta_rad), 0.01) << r.out;
  // The calibrated decision's evidence: significance against chance, the separation from the
  // runner-up, the consistency count, each beside what it needed.
  EXPECT_GE(jsonNumber(r.out, "significance"), jsonNumber(r.out, "significance_required"));
  EXPECT_NEAR(jsonNumber(r.out, "significance_required"), 3.090, 0.001) << r.out;
  EXPECT_NE(r.out.find("\"separation_tested\": true"), std::string::npos) << r.out;
  EXPECT_GE(jsonNumber(r.out, "separation"), jsonNumber(r.out, "separation_required"));
  EXPECT_LE(jsonNumber(r.out, "contradicted_regions"), jsonNumber(r.out, "allowed_contradictions"));
  EXPECT_NE(r.out.find("\"runner_up\": {\"x_m\": "), std::string::npos) << r.out;
  EXPECT_GT(jsonNumber(r.out, "rivals_tested"), 0);
  // The human-readable form says the same.
  const ToolRun text = run(dir, "align " + q(kWillow) + " " + q(dir.file("b.yaml")));
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("significance:"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("separation:"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("decision:           accepted"), std::string::npos) << text.out;
}

TEST(DeltamapMapToolTest, AlignRefusesNoiseWithExitCodeTwo) {
  TempDir dir;
  // Random walls over free space, at the office's resolution.
  deltamap::core::ProbabilityGrid noise;
  noise.geometry = deltamap::core::GridGeometry::create({}, 0.05, 200, 200).value();
  noise.cells.assign(200 * 200, 0);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> cell(0, 199), length(10, 60), dir4(0, 3);
  for (int i = 0; i < 60; ++i) {
    int x = cell(rng), y = cell(rng);
    const int d = dir4(rng), n = length(rng);
    for (int k = 0; k < n && x >= 0 && y >= 0 && x < 200 && y < 200; ++k) {
      noise.cells[static_cast<std::size_t>(y) * 200 + x] = 100;
      x += d == 0 ? 1 : d == 1 ? -1 : 0;
      y += d == 2 ? 1 : d == 3 ? -1 : 0;
    }
  }
  ASSERT_TRUE(deltamap::hal::saveRosMap(dir.file("noise.yaml"), noise).isOk());
  const ToolRun r = run(dir, "align --json " + q(kWillow) + " " + q(dir.file("noise.yaml")) +
                                 " --out " + q(dir.file("merged.yaml")));
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_NE(r.out.find("\"accepted\": false"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"reason\": \"refused: "), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(dir.file("merged.yaml")));
}

TEST(DeltamapMapToolTest, InfoOnTheWarehouseMap) {
  TempDir dir;
  const ToolRun r = run(dir, "info " + q(kWarehouse));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("size:       1536 x 1504 cells"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("resolution: 0.02 m/cell"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("origin:     x -10 m, y -20.24 m, yaw 0 rad"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("cells:      2310144 = free "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("known box:  cells x ["), std::string::npos) << r.out;
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST(DeltamapMapToolTest, InfoJsonCountsAddUp) {
  TempDir dir;
  const ToolRun r = run(dir, "info --json " + q(kWillow));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(lineCount(r.out), 1);
  EXPECT_NE(r.out.find("\"width\": 1165, \"height\": 945"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"resolution\": 0.05"), std::string::npos) << r.out;
  auto field = [&](const std::string& key) {
    const std::size_t at = r.out.find("\"" + key + "\": ");
    EXPECT_NE(at, std::string::npos) << key;
    return at == std::string::npos ? -1LL : std::stoll(r.out.substr(at + key.size() + 4));
  };
  const long long free = field("free"), occupied = field("occupied"), unknown = field("unknown");
  EXPECT_GT(free, 0);
  EXPECT_GT(occupied, 0);
  EXPECT_GT(unknown, 0);
  EXPECT_EQ(free + occupied + unknown, 1165LL * 945LL);
}

TEST(DeltamapMapToolTest, DiffOfAMapWithItselfAgreesEverywhere) {
  TempDir dir;
  const ToolRun r = run(dir, "diff --json " + q(kWarehouse) + " " + q(kWarehouse));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"disagree\": 0,"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"acceptance_index\": 1.000000"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"known_only_in_a\": 0, \"known_only_in_b\": 0"), std::string::npos)
      << r.out;
  // agree = every known cell: the same count info reports as free + occupied.
  const ToolRun info = run(dir, "info --json " + q(kWarehouse));
  ASSERT_EQ(info.exit_code, 0);
  auto field = [](const std::string& text, const std::string& key) {
    const std::size_t at = text.find("\"" + key + "\": ");
    return at == std::string::npos ? -1LL : std::stoll(text.substr(at + key.size() + 4));
  };
  EXPECT_EQ(field(r.out, "agree"), field(info.out, "free") + field(info.out, "occupied"));
  EXPECT_GT(field(r.out, "agree"), 0);
}

TEST(DeltamapMapToolTest, DiffSeesAnEditedCopy) {
  TempDir dir;
  // Convert to a copy, then overwrite a band of the copy's image with black (occupied).
  const ToolRun c = run(dir, "convert " + q(kWarehouse) + " " + q(dir.file("copy.yaml")));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  std::string pgm = readAll(dir.file("copy.pgm"));
  const std::size_t data = pgm.size() - 1536u * 1504u;
  int changed_free = 0;
  for (std::size_t i = data + 700u * 1536u; i < data + 710u * 1536u; ++i) {
    if (static_cast<unsigned char>(pgm[i]) == 254) ++changed_free;
    pgm[i] = 0;
  }
  ASSERT_GT(changed_free, 0);
  std::ofstream(dir.file("copy.pgm"), std::ios::binary) << pgm;
  const ToolRun r = run(dir, "diff " + q(kWarehouse) + " " + q(dir.file("copy.yaml")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("disagree:         " + std::to_string(changed_free) + "\n"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("acceptance index: 1.000000"), std::string::npos) << r.out;
}

TEST(DeltamapMapToolTest, DiffRefusesDifferentGeometries) {
  TempDir dir;
  const ToolRun r = run(dir, "diff " + q(kWarehouse) + " " + q(kWillow));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("different geometry"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1536x1504"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1165x945"), std::string::npos) << r.err;
}

TEST(DeltamapMapToolTest, PngRendersTheMap) {
  TempDir dir;
  const ToolRun r = run(dir, "png " + q(kWillow) + " " + q(dir.file("willow.png")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat image = cv::imread(dir.file("willow.png"), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 1165);
  EXPECT_EQ(image.rows, 945);
  EXPECT_EQ(image.type(), CV_8UC1);
}

// A 24 × 16 map: free inside, unknown in the left three columns.
deltamap::core::ProbabilityGrid smallMap() {
  deltamap::core::ProbabilityGrid m;
  m.geometry = *deltamap::core::GridGeometry::create({1.0, -2.0, 0.0}, 0.1, 24, 16);
  m.cells.assign(24 * 16, 0);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 3; ++x) m.cells[y * 24 + x] = -1;
  }
  return m;
}

TEST(DeltamapMapToolTest, DiffWritesADifferencePicture) {
  TempDir dir;
  deltamap::core::ProbabilityGrid a = smallMap(), b = smallMap();
  auto at = [](int x, int y) { return static_cast<std::size_t>(y) * 24 + x; };
  a.cells[at(5, 2)] = 100;   // occupied only in a (free in b): red
  b.cells[at(9, 12)] = 100;  // occupied only in b: blue
  a.cells[at(14, 7)] = 100;  // occupied in both: black
  b.cells[at(14, 7)] = 100;
  b.cells[at(1, 4)] = 0;  // free in b, unknown in a: light yellow
  ASSERT_TRUE(deltamap::hal::saveRosMap(dir.file("a.yaml"), a).isOk());
  ASSERT_TRUE(deltamap::hal::saveRosMap(dir.file("b.yaml"), b).isOk());
  const ToolRun r = run(dir, "diff " + q(dir.file("a.yaml")) + " " + q(dir.file("b.yaml")) +
                                 " --png " + q(dir.file("diff.png")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("disagree:         2\n"), std::string::npos) << r.out;
  const std::string png = readAll(dir.file("diff.png"));
  ASSERT_GE(png.size(), 8u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  const auto image = deltamap::hal::decodePng(png, 1 << 20);
  ASSERT_TRUE(image.isOk()) << image.status().toString();
  ASSERT_EQ(image->width, 24);
  ASSERT_EQ(image->height, 16);
  ASSERT_EQ(image->channels, 3);
  // Image row 0 is the map's top row (max y).
  auto pixel = [&](int x, int y) {
    const std::size_t i = (static_cast<std::size_t>(15 - y) * 24 + x) * 3;
    return std::string{static_cast<char>(image->pixels[i]), static_cast<char>(image->pixels[i + 1]),
                       static_cast<char>(image->pixels[i + 2])};
  };
  auto rgb = [](int red, int green, int blue) {
    return std::string{static_cast<char>(red), static_cast<char>(green), static_cast<char>(blue)};
  };
  EXPECT_EQ(pixel(5, 2), rgb(230, 0, 0));
  EXPECT_EQ(pixel(9, 12), rgb(0, 60, 255));
  EXPECT_EQ(pixel(14, 7), rgb(0, 0, 0));
  EXPECT_EQ(pixel(1, 4), rgb(250, 240, 170));
  EXPECT_EQ(pixel(20, 10), rgb(254, 254, 254));  // free in both
  EXPECT_EQ(pixel(0, 0), rgb(205, 205, 205));    // unknown in both
  int red = 0;
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 24; ++x) red += pixel(x, y) == rgb(230, 0, 0);
  }
  EXPECT_EQ(red, 1);
  // Without --png no picture is written.
  std::filesystem::remove(dir.file("diff.png"));
  const ToolRun plain = run(dir, "diff " + q(dir.file("a.yaml")) + " " + q(dir.file("b.yaml")));
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  for (const auto& entry : std::filesystem::directory_iterator(dir.file(""))) {
    EXPECT_NE(entry.path().extension(), ".png") << entry.path();
  }
  // An unwritable picture is a one-line error.
  const ToolRun bad = run(dir, "diff " + q(dir.file("a.yaml")) + " " + q(dir.file("b.yaml")) +
                                   " --png " + q(dir.file("no/such/dir/diff.png")));
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_EQ(lineCount(bad.err), 1) << bad.err;
  EXPECT_EQ(bad.err.rfind("deltamap-map: ", 0), 0u) << bad.err;
}

TEST(DeltamapMapToolTest, ConvertToScaleRoundTripsThroughDiff) {
  TempDir dir;
  const ToolRun c =
      run(dir, "convert --mode scale " + q(kWillow) + " " + q(dir.file("scale.yaml")));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_NE(readAll(dir.file("scale.yaml")).find("mode: scale"), std::string::npos);
  const ToolRun r = run(dir, "diff --json " + q(kWillow) + " " + q(dir.file("scale.yaml")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"disagree\": 0,"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"known_only_in_a\": 0, \"known_only_in_b\": 0"), std::string::npos)
      << r.out;
}

TEST(DeltamapMapToolTest, ErrorsAreOneLineAndNonZero) {
  TempDir dir;
  std::ofstream(dir.file("bad.yaml")) << "image: m.pgm\nresolution: 0.1\n";
  const std::string cases[] = {
      "info " + q(dir.file("missing.yaml")),
      "info " + q(dir.file("bad.yaml")),
      "png " + q(kWillow) + " " + q(dir.file("no/such/dir/out.png")),
      "convert --mode fancy " + q(kWillow) + " " + q(dir.file("x.yaml")),
      "diff " + q(kWillow),
      "frobnicate",
      "",
  };
  for (const std::string& args : cases) {
    const ToolRun r = run(dir, args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_EQ(lineCount(r.err), 1) << args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("deltamap-map: ", 0), 0u) << r.err;
  }
  const ToolRun missing = run(dir, "info " + q(dir.file("missing.yaml")));
  EXPECT_NE(missing.err.find("missing.yaml"), std::string::npos) << missing.err;
  const ToolRun bad = run(dir, "info " + q(dir.file("bad.yaml")));
  EXPECT_NE(bad.err.find("missing key 'origin'"), std::string::npos) << bad.err;
}

}  // namespace
