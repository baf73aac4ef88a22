#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "core/merge/map_aligner.h"
#include "tools/deltamap_align_suite/generator.h"
#include "tools/deltamap_align_suite/suite.h"

namespace deltamap::tools::align_suite {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::uint8_t kFree = static_cast<std::uint8_t>(core::CellState::kFree);
constexpr std::uint8_t kOcc = static_cast<std::uint8_t>(core::CellState::kOccupied);
constexpr std::uint8_t kUnk = static_cast<std::uint8_t>(core::CellState::kUnknown);

std::string sharedDir() {
  const char* env = std::getenv("DELTAMAP_SHARED_DIR");
  return env != nullptr ? env : DELTAMAP_SHARED_DIR;
}

class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "deltamap_align_suite_test_XXXXXX").string();
    path_ = mkdtemp(pattern.data()) ? pattern : std::string();
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// The four buildings of the evaluation set, loaded once (the CARMEN maps built into a
// temporary folder of the test's own).
class AlignSuiteTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cache_ = new TempDir();
    BuildingSources sources = BuildingSources::fromSharedDir(sharedDir());
    sources.cache_dir = cache_->path();
    SuiteSet set;
    ASSERT_TRUE(suiteSet("evaluation", &set));
    core::Result<std::vector<Building>> b = loadBuildings(sources, set.buildings, nullptr);
    ASSERT_TRUE(b.isOk()) << b.status().toString() << " (shared data in " << sharedDir() << ")";
    buildings_ = new std::vector<Building>(std::move(b).value());
  }
  static void TearDownTestSuite() {
    delete buildings_;
    buildings_ = nullptr;
    delete cache_;
    cache_ = nullptr;
  }
  static std::vector<Building>* buildings_;
  static TempDir* cache_;
};
std::vector<Building>* AlignSuiteTest::buildings_ = nullptr;
TempDir* AlignSuiteTest::cache_ = nullptr;

TEST(AlignSuiteGeneratorTest, ResampleToResolutionKeepsWallsAndFreeSpace) {
  // 0.02 m cells: free everywhere, a one-cell wall along x at row 10, unknown in the top rows.
  core::TriStateGrid fine;
  fine.geometry = core::GridGeometry::create({}, 0.02, 50, 50).value();
  fine.cells.assign(50 * 50, kFree);
  for (int x = 0; x < 50; ++x) fine.cells[10 * 50 + x] = kOcc;
  for (int y = 40; y < 50; ++y) {
    for (int x = 0; x < 50; ++x) fine.cells[static_cast<std::size_t>(y) * 50 + x] = kUnk;
  }
  const core::TriStateGrid coarse = resampleToResolution(fine, 0.05);
  EXPECT_DOUBLE_EQ(coarse.geometry.resolution(), 0.05);
  ASSERT_EQ(coarse.geometry.width(), 20);
  ASSERT_EQ(coarse.geometry.height(), 20);
  auto at = [&](int x, int y) { return coarse.cells[static_cast<std::size_t>(y) * 20 + x]; };
  for (int x = 0; x < 20; ++x) {
    EXPECT_EQ(at(x, 4), kOcc) << x;    // the wall (fine row 10 lies in coarse row 4)
    EXPECT_EQ(at(x, 10), kFree) << x;  // open floor
    EXPECT_EQ(at(x, 18), kUnk) << x;   // unobserved
  }
}

TEST_F(AlignSuiteTest, TrialsAreDeterministicAndCycleTheCases) {
  const GeneratorOptions options;
  const int nb = static_cast<int>(buildings_->size());
  for (int index : {0, 7, 3 * kCaseKinds + 3}) {
    const core::Result<Trial> a = generateTrial(*buildings_, index, 77, options);
    const core::Result<Trial> b = generateTrial(*buildings_, index, 77, options);
    ASSERT_TRUE(a.isOk()) << a.status().toString();
    ASSERT_TRUE(b.isOk());
    EXPECT_EQ(a->map.cells, b->map.cells);
    EXPECT_EQ(a->second.cells, b->second.cells);
    EXPECT_EQ(a->detail, b->detail);
    EXPECT_EQ(static_cast<int>(a->kind), index % kCaseKinds);
    EXPECT_EQ(a->building, (*buildings_)[static_cast<std::size_t>((index / kCaseKinds) % nb)].name);
    EXPECT_EQ(a->seed, 77u + static_cast<unsigned>(index));
    // Another seed, another trial.
    const core::Result<Trial> c = generateTrial(*buildings_, index, 78, options);
    ASSERT_TRUE(c.isOk());
    EXPECT_NE(a->second.cells, c->second.cells);
  }
}

TEST_F(AlignSuiteTest, TrialsFollowTheIssueRanges) {
  const GeneratorOptions o;
  for (int index = 0; index < 4 * kCaseKinds; ++index) {
    const core::Result<Trial> t = generateTrial(*buildings_, index, 4242, o);
    ASSERT_TRUE(t.isOk()) << t.status().toString();
    EXPECT_DOUBLE_EQ(t->second.geometry.resolution(), kSuiteResolutionM);
    const core::GridGeometry& g = t->second.geometry;
    double cx, cy;
    g.gridToWorld(0.5 * g.width(), 0.5 * g.height(), &cx, &cy);
    switch (t->kind) {
      case CaseKind::kWholeMap:
        ASSERT_TRUE(t->has_truth);
        EXPECT_FALSE(t->has_prior);
        EXPECT_LE(std::abs(t->truth.theta_rad), o.max_rotation_deg * kPi / 180.0 + 1e-9);
        break;
      case CaseKind::kPatchWithPrior:
      case CaseKind::kViewWithPrior: {
        ASSERT_TRUE(t->has_truth && t->has_prior) << t->detail;
        EXPECT_GE(g.widthMeters(), o.min_patch_m - kSuiteResolutionM);
        EXPECT_LE(g.widthMeters(), o.max_patch_m + kSuiteResolutionM);
        // The prior is off by at most ±0.5 m per axis at the patch centre and ±5°.
        double px, py, tx, ty;
        t->prior.T_first_second.transformPoint(cx, cy, &px, &py);
        t->truth.transformPoint(cx, cy, &tx, &ty);
        EXPECT_LE(std::abs(px - tx), o.prior_error_m + 1e-9) << t->detail;
        EXPECT_LE(std::abs(py - ty), o.prior_error_m + 1e-9) << t->detail;
        EXPECT_LE(
            std::abs(core::normalizeAngle(t->prior.T_first_second.theta_rad - t->truth.theta_rad)),
            o.prior_error_deg * kPi / 180.0 + 1e-9);
        EXPECT_GE(t->prior.search_radius_m, std::sqrt(2.0) * o.prior_error_m);
        EXPECT_GE(t->prior.search_angle_rad, o.prior_error_deg * kPi / 180.0);
        break;
      }
      case CaseKind::kPatchNoPrior:
      case CaseKind::kViewNoPrior:
        ASSERT_TRUE(t->has_truth);
        EXPECT_FALSE(t->has_prior);
        EXPECT_GE(g.widthMeters(), o.min_patch_m - kSuiteResolutionM);
        EXPECT_LE(g.widthMeters(), o.max_patch_m + kSuiteResolutionM);
        break;
      case CaseKind::kNegative:
        EXPECT_FALSE(t->has_truth) << t->detail;
        break;
    }
    if (t->has_truth) {
      // The truth overlays the second map on the first (speckle, goods and clutter aside),
      // and a transform 0.5 m off does not.
      const core::Result<core::TransformedAgreement> right =
          core::transformedAgreement(t->map, t->second, t->truth);
      const core::Result<core::TransformedAgreement> off = core::transformedAgreement(
          t->map, t->second, core::Pose2{0.5, 0.0, 0.0}.compose(t->truth));
      ASSERT_TRUE(right.isOk() && off.isOk());
      EXPECT_GT(right->index(), 0.9) << t->detail;
      EXPECT_GT(right->index(), off->index()) << t->detail;
    }
  }
}

// The "slice" set (the evaluation's four buildings, ACES among them, which was never looked at
// while tuning; seeds of its own): every case on every building, twice. What the full suite
// must hold holds here: nothing wrong is accepted, and right answers are accepted in most
// trials.
TEST_F(AlignSuiteTest, SliceAcceptsNothingWrong) {
  SuiteSet set;
  ASSERT_TRUE(suiteSet("slice", &set));
  const int trials = 2 * kCaseKinds * static_cast<int>(buildings_->size());
  const core::MapAligner aligner(core::MapAlignerOptions{});
  SuiteTable table;
  for (int i = 0; i < trials; ++i) {
    const core::Result<Trial> t = generateTrial(*buildings_, i, set.base_seed, GeneratorOptions{});
    ASSERT_TRUE(t.isOk()) << t.status().toString();
    const Outcome o = runTrial(*t, aligner);
    EXPECT_FALSE(o.error) << o.message;
    EXPECT_FALSE(o.accepted && !o.right)
        << "trial " << i << " accepted wrongly: " << t->detail << ": " << o.message;
    table.add(*t, o);
  }
  std::printf("%s", table.markdown().c_str());
  auto rate = [&](CaseKind k) {
    const RowCounts& r = table.cases[static_cast<int>(k)];
    return r.trials == 0 ? 0.0 : static_cast<double>(r.right_accepted) / r.trials;
  };
  for (const RowCounts& r : table.cases) EXPECT_EQ(r.wrong_accepted, 0);
  EXPECT_EQ(table.cases[static_cast<int>(CaseKind::kNegative)].refused,
            table.cases[static_cast<int>(CaseKind::kNegative)].trials);
  EXPECT_GE(rate(CaseKind::kWholeMap), 0.85);
  EXPECT_GE(rate(CaseKind::kPatchWithPrior), 0.75);
  EXPECT_GE(rate(CaseKind::kPatchNoPrior), 0.6);
}

// The command prints the table with denominators and one CSV line per trial.
TEST(AlignSuiteToolTest, PrintsTheTableWithDenominators) {
  TempDir dir;
  const std::string out = dir.path() + "/out.txt", csv = dir.path() + "/trials.csv";
  const std::string command = "DELTAMAP_SHARED_DIR='" + sharedDir() +
                              "' '" DELTAMAP_BINARY_DIR
                              "/bin/deltamap-align-suite' --set tuning --buildings warehouse "
                              "--trials 6 --csv '" +
                              csv + "' >'" + out + "' 2>/dev/null";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  std::ifstream in(out);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("| case | right and accepted | wrong accepted |"), std::string::npos) << text;
  EXPECT_NE(text.find("| **whole maps** | "), std::string::npos) << text;
  EXPECT_NE(text.find(" / 1 ("), std::string::npos) << text;  // denominators
  EXPECT_NE(text.find("| **negatives** | - | "), std::string::npos) << text;
  std::ifstream lines(csv);
  int n = 0;
  for (std::string line; std::getline(lines, line);) ++n;
  EXPECT_EQ(n, 1 + 6);  // header + one per trial
}

}  // namespace
}  // namespace deltamap::tools::align_suite
