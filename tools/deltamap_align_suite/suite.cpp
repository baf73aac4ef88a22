#include "tools/deltamap_align_suite/suite.h"

#include <time.h>
#include <algorithm>

#include <chrono>
#include <cmath>
#include <cstdio>

namespace deltamap::tools::align_suite {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string percent(int n, int d) {
  char buffer[64];
  if (d == 0) return "-";
  std::snprintf(buffer, sizeof(buffer), "%d / %d (%.1f %%)", n, d, 100.0 * n / d);
  return buffer;
}

std::string median(std::vector<double> v) {
  if (v.empty()) return "-";
  std::sort(v.begin(), v.end());
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.0f ms", 1000.0 * v[v.size() / 2]);
  return buffer;
}

std::string csvField(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

bool suiteSet(const std::string& name, SuiteSet* set) {
  if (name == "tuning") {
    *set = {"tuning", {"willow", "warehouse", "intel"}, 1000};
    return true;
  }
  if (name == "evaluation") {
    *set = {"evaluation", {"willow", "warehouse", "intel", "aces"}, 7000000};
    return true;
  }
  if (name == "slice") {
    *set = {"slice", {"willow", "warehouse", "intel", "aces"}, 300000};
    return true;
  }
  return false;
}

double maxDisplacement(const core::TriStateGrid& second, const core::Pose2& a,
                       const core::Pose2& b) {
  // The displacement is convex in the point, so its maximum over the known cells lies on
  // their hull: the extreme known cell of each row is enough.
  const core::GridGeometry& g = second.geometry;
  double worst = 0.0;
  auto visit = [&](int x, int y) {
    double wx, wy, ax, ay, bx, by;
    g.cellCenter({x, y}, &wx, &wy);
    a.transformPoint(wx, wy, &ax, &ay);
    b.transformPoint(wx, wy, &bx, &by);
    worst = std::max(worst, std::hypot(ax - bx, ay - by));
  };
  const auto kUnknown = static_cast<std::uint8_t>(core::CellState::kUnknown);
  for (int y = 0; y < g.height(); ++y) {
    const std::uint8_t* row = second.cells.data() + static_cast<std::size_t>(y) * g.width();
    int first = -1, last = -1;
    for (int x = 0; x < g.width(); ++x) {
      if (row[x] == kUnknown) continue;
      if (first < 0) first = x;
      last = x;
    }
    if (first >= 0) {
      visit(first, y);
      visit(last, y);
    }
  }
  return worst;
}

Outcome runTrial(const Trial& trial, const core::MapAligner& aligner) {
  Outcome out;
  timespec c0{}, c1{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
  core::Result<core::AlignmentResult> r =
      trial.has_prior ? aligner.alignLocal(trial.map, trial.second, trial.prior)
                      : aligner.align(trial.map, trial.second);
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
  out.seconds = static_cast<double>(c1.tv_sec - c0.tv_sec) + 1e-9 * (c1.tv_nsec - c0.tv_nsec);
  if (!r.isOk()) {
    out.error = true;
    out.message = r.status().toString();
    return out;
  }
  out.result = std::move(r).value();
  out.accepted = out.result.accepted;
  out.message = out.result.reason;
  if (trial.has_truth) {
    out.max_error_m = maxDisplacement(trial.second, out.result.transform(), trial.truth);
    out.rotation_error_deg =
        std::abs(core::normalizeAngle(out.result.theta_rad - trial.truth.theta_rad)) * 180.0 / kPi;
    out.right = out.max_error_m <= kRightToleranceCells * trial.second.geometry.resolution() + 1e-9;
  }
  return out;
}

void RowCounts::add(const Trial& trial, const Outcome& o) {
  ++trials;
  if (o.error) {
    ++errors;
    ++refused;  // an error merges nothing
    return;
  }
  seconds.push_back(o.seconds);
  if (!o.accepted) {
    ++refused;
    if (trial.has_truth && o.right) ++right_refused;
  } else if (trial.has_truth && o.right) {
    ++right_accepted;
  } else {
    ++wrong_accepted;
  }
}

void SuiteTable::add(const Trial& trial, const Outcome& outcome) {
  const int k = static_cast<int>(trial.kind);
  cases[k].add(trial, outcome);
  auto& rows = by_building[k];
  auto it = std::find_if(rows.begin(), rows.end(),
                         [&](const auto& row) { return row.first == trial.building; });
  if (it == rows.end()) {
    rows.emplace_back(trial.building, RowCounts{});
    it = rows.end() - 1;
  }
  it->second.add(trial, outcome);
  if (trial.kind == CaseKind::kNegative)
    negatives[static_cast<int>(trial.negative)].add(trial, outcome);
}

std::string SuiteTable::markdown() const {
  std::string s =
      "| case | right and accepted | wrong accepted | refused (of them right) | median CPU time |\n"
      "| --- | --- | --- | --- | --- |\n";
  auto line = [&](const std::string& name, const RowCounts& r, bool negative) {
    char buffer[512];
    std::snprintf(buffer, sizeof(buffer), "| %s | %s | %s | %d (%d) | %s |\n", name.c_str(),
                  negative ? "-" : percent(r.right_accepted, r.trials).c_str(),
                  percent(r.wrong_accepted, r.trials).c_str(), r.refused, r.right_refused,
                  median(r.seconds).c_str());
    s += buffer;
  };
  for (int k = 0; k < kCaseKinds; ++k) {
    const bool negative = k == static_cast<int>(CaseKind::kNegative);
    if (cases[k].trials == 0) continue;
    line(std::string("**") + caseKindName(static_cast<CaseKind>(k)) + "**", cases[k], negative);
    for (const auto& [name, r] : by_building[k]) line("&nbsp;&nbsp;" + name, r, negative);
    if (negative) {
      for (int n = 0; n < kNegativeKinds; ++n) {
        if (negatives[n].trials == 0) continue;
        line(std::string("&nbsp;&nbsp;") + negativeKindName(static_cast<NegativeKind>(n)),
             negatives[n], true);
      }
    }
  }
  if (int errors = cases[0].errors + cases[1].errors + cases[2].errors + cases[3].errors;
      errors > 0) {
    s += "\n" + std::to_string(errors) + " alignments returned an error (counted as refused)\n";
  }
  return s;
}

std::string csvHeader() {
  return "index,seed,case,negative,building,source,has_prior,accepted,right,max_error_m,"
         "rotation_error_deg,seconds,acceptance,overlap_cells,occupied_agreement,"
         "hypotheses,reason,detail\n";
}

std::string csvLine(const Trial& trial, const Outcome& o) {
  char buffer[512];
  const core::AlignmentResult& r = o.result;
  std::snprintf(
      buffer, sizeof(buffer), "%d,%llu,%d,%d,%s,%s,%d,%d,%d,%.4f,%.3f,%.4f,%.4f,%lld,%.4f,%zu,",
      trial.index, static_cast<unsigned long long>(trial.seed), static_cast<int>(trial.kind),
      trial.kind == CaseKind::kNegative ? static_cast<int>(trial.negative) : -1,
      trial.building.c_str(), trial.source.c_str(), trial.has_prior ? 1 : 0, o.accepted ? 1 : 0,
      o.right ? 1 : 0, o.max_error_m, o.rotation_error_deg, o.seconds, r.acceptance,
      static_cast<long long>(r.overlap_cells), r.occupied_agreement, r.hypotheses.size());
  return buffer + csvField(o.message) + "," + csvField(trial.detail) + "\n";
}

}  // namespace deltamap::tools::align_suite
