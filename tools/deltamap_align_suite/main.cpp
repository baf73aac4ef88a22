// deltamap-align-suite: the real-map alignment suite of issue #13. Generates seeded trials
// from real buildings (whole-map pairs, Δ-map patches with and without a prior, negatives),
// aligns each with MapAligner and prints the table of right / wrong / refused.
#include <stdlib.h>
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/merge/map_aligner.h"
#include "hal/files/ros_map.h"
#include "tools/deltamap_align_suite/generator.h"
#include "tools/deltamap_align_suite/suite.h"

namespace {

namespace fs = std::filesystem;
using namespace deltamap;
using namespace deltamap::tools::align_suite;

int fail(const std::string& message) {
  std::fprintf(stderr, "deltamap-align-suite: %s\n", message.c_str());
  return 1;
}

// Progress line with an ETA on stderr, at most a few times a second.
class Progress {
 public:
  void operator()(int done, int total, const SuiteTable& table) {
    const auto now = std::chrono::steady_clock::now();
    if (done != total && now - last_ < std::chrono::milliseconds(500)) return;
    last_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double eta = done == 0 ? 0.0 : elapsed * (double(total) / double(done) - 1.0);
    int wrong = 0;
    for (const RowCounts& r : table.cases) wrong += r.wrong_accepted;
    std::fprintf(stderr,
                 "\r  trials %d/%d (%3.0f%%)  wrong accepted %d  elapsed %6.1f s  eta %6.1f s",
                 done, total, 100.0 * done / (total ? total : 1), wrong, elapsed, eta);
    if (done == total) std::fprintf(stderr, "\n");
  }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_{};
};

std::vector<std::string> splitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t end = s.find(',', start);
    const std::string item =
        s.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!item.empty()) out.push_back(item);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return out;
}

// Writes a trial's two maps (and the command that aligns them) into dir/trial-<index>/.
core::Status dumpTrial(const std::string& dir, const Trial& t, const Outcome& o) {
  const std::string folder = dir + "/trial-" + std::to_string(t.index);
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) return core::Status(core::StatusCode::kIoError, folder + ": " + ec.message());
  if (auto s = hal::saveRosMap(folder + "/a.yaml", core::toProbabilityGrid(t.map)); !s.isOk()) {
    return s;
  }
  if (auto s = hal::saveRosMap(folder + "/b.yaml", core::toProbabilityGrid(t.second)); !s.isOk()) {
    return s;
  }
  std::ofstream info(folder + "/trial.txt");
  info << "case: " << caseKindName(t.kind) << "\n";
  if (t.kind == CaseKind::kNegative) info << "negative: " << negativeKindName(t.negative) << "\n";
  info << "detail: " << t.detail << "\n";
  if (t.has_truth) {
    info << "truth (B in A): " << t.truth.x_m << " " << t.truth.y_m << " " << t.truth.theta_rad
         << "\n";
  }
  info << "result: " << (o.accepted ? "accepted" : "refused") << ", max error " << o.max_error_m
       << " m, " << o.message << "\n";
  info << "deltamap-map align --json " << folder << "/a.yaml " << folder << "/b.yaml";
  if (t.has_prior) {
    info << " --prior " << t.prior.T_first_second.x_m << " " << t.prior.T_first_second.y_m << " "
         << t.prior.T_first_second.theta_rad << " --search-radius " << t.prior.search_radius_m
         << " --search-angle " << t.prior.search_angle_rad * 180.0 / 3.14159265358979323846;
  }
  info << "\n";
  return core::Status::ok();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "deltamap-align-suite: the real-map alignment suite (issue #13): seeded whole-map pairs, "
      "Δ-map patches with and without a prior, and negatives from real buildings, aligned by "
      "MapAligner; prints right / wrong / refused per case"};
  // The shared data folder: $DELTAMAP_SHARED_DIR, else the one beside the source tree.
  const char* shared_env = std::getenv("DELTAMAP_SHARED_DIR");
  std::string set_name = "evaluation", buildings_arg;
  std::string shared_dir = shared_env != nullptr ? shared_env : DELTAMAP_DEFAULT_SHARED_DIR;
  std::string cache_dir, csv_path, dump_dir;
  int trials = 400, start = 0;
  long long seed = -1;
  bool dump_all = false;
  app.add_option("--set", set_name,
                 "tuning (willow, warehouse, intel; seeds from 1000), evaluation (adds aces, "
                 "held out of tuning; seeds from 7000000) or slice (the evaluation's buildings, "
                 "seeds from 300000: make test)")
      ->capture_default_str();
  app.add_option("--trials", trials, "number of trials (cycling case, building, negative kind)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  app.add_option("--start", start, "index of the first trial")->capture_default_str();
  app.add_option("--seed", seed, "base seed (default: the set's); trial i uses seed + i");
  app.add_option("--buildings", buildings_arg,
                 "comma-separated buildings instead of the set's (willow, warehouse, intel, aces)");
  app.add_option("--shared", shared_dir,
                 "the shared data folder (data/maps/, data/carmen/; default $DELTAMAP_SHARED_DIR "
                 "or the folder beside the source tree)")
      ->capture_default_str();
  app.add_option("--cache", cache_dir,
                 "keep the maps built from the CARMEN logs here and reuse them (default: build "
                 "them into a temporary folder)");
  app.add_option("--csv", csv_path, "write one line per trial here");
  app.add_option("--dump", dump_dir,
                 "write the maps of every wrongly accepted or refused trial here (trial-N/)");
  app.add_flag("--dump-all", dump_all, "with --dump: every trial");
  core::MapAlignerOptions aligner_options;
  app.add_option("--false-accept-probability", aligner_options.false_accept_probability,
                 "the aligner's level for its significance, separation and consistency tests")
      ->capture_default_str()
      ->check(CLI::Range(1e-12, 0.5));
  CLI11_PARSE(app, argc, argv);

  SuiteSet set;
  if (!suiteSet(set_name, &set)) {
    return fail("unknown set '" + set_name + "' (tuning, evaluation, slice)");
  }
  if (!buildings_arg.empty()) set.buildings = splitCommas(buildings_arg);
  if (seed >= 0) set.base_seed = static_cast<std::uint64_t>(seed);

  BuildingSources sources = BuildingSources::fromSharedDir(shared_dir);
  std::string temp_dir;
  if (cache_dir.empty()) {
    std::string pattern = (fs::temp_directory_path() / "deltamap_align_suite_XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) return fail("cannot make a temporary folder");
    temp_dir = pattern;
    cache_dir = temp_dir;
  }
  sources.cache_dir = cache_dir;
  std::printf("set %s: buildings", set.name.c_str());
  for (const std::string& b : set.buildings) std::printf(" %s", b.c_str());
  std::printf("; trials %d from index %d, seeds %llu..%llu\n", trials, start,
              static_cast<unsigned long long>(set.base_seed + start),
              static_cast<unsigned long long>(set.base_seed + start + trials - 1));
  auto buildings = loadBuildings(
      sources, set.buildings, [](const std::string& line) { std::printf("  %s\n", line.c_str()); });
  if (!temp_dir.empty()) {
    std::error_code ignored;
    fs::remove_all(temp_dir, ignored);
  }
  if (!buildings.isOk()) return fail(buildings.status().message());
  for (const Building& b : *buildings) {
    std::printf("  %s: %d x %d cells at %.2f m\n", b.name.c_str(), b.map.geometry.width(),
                b.map.geometry.height(), b.map.geometry.resolution());
  }
  std::fflush(stdout);

  std::ofstream csv;
  if (!csv_path.empty()) {
    csv.open(csv_path);
    if (!csv) return fail(csv_path + ": cannot write");
    csv << csvHeader();
  }
  const core::MapAligner aligner(aligner_options);
  const GeneratorOptions options;
  SuiteTable table;
  Progress progress;
  double generation_s = 0.0, alignment_s = 0.0;
  for (int i = start; i < start + trials; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    core::Result<Trial> trial = generateTrial(*buildings, i, set.base_seed, options);
    generation_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!trial.isOk()) return fail("trial " + std::to_string(i) + ": " + trial.status().message());
    const Outcome outcome = runTrial(*trial, aligner);
    alignment_s += outcome.seconds;
    table.add(*trial, outcome);
    if (csv.is_open()) csv << csvLine(*trial, outcome) << std::flush;
    const bool failed = outcome.accepted ? !outcome.right : trial->has_truth;
    if (!dump_dir.empty() && (dump_all || failed)) {
      if (auto s = dumpTrial(dump_dir, *trial, outcome); !s.isOk()) return fail(s.message());
    }
    progress(i - start + 1, trials, table);
  }
  std::printf("\n%s", table.markdown().c_str());
  std::printf(
      "\nright: every known cell of the second map within %.0f cells (%.2f m) of its true place; "
      "negatives have no right answer.\n",
      kRightToleranceCells, kRightToleranceCells * kSuiteResolutionM);
  std::printf("time: generating %.1f s (wall), aligning %.1f s (CPU)\n", generation_s, alignment_s);
  return 0;
}
