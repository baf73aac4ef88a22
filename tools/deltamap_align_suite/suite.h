#pragma once

// Runs the alignment suite's trials through MapAligner and judges them: right (every known
// cell of the second map lands within kRightToleranceCells of where it belongs) and accepted,
// wrong and accepted, refused; prints the table with denominators.

#include <string>
#include <vector>

#include "core/merge/map_aligner.h"
#include "tools/deltamap_align_suite/generator.h"

namespace deltamap::tools::align_suite {

// An alignment is right when no known cell of the second map lands farther than this from
// its true place (cells of kSuiteResolutionM).
constexpr double kRightToleranceCells = 2.0;

// The named sets: the tuning set is what the aligner was tuned on; the evaluation set uses
// other seeds and adds a building never looked at while tuning.
struct SuiteSet {
  std::string name;
  std::vector<std::string> buildings;
  std::uint64_t base_seed = 0;
};
// "tuning": willow, warehouse, intel; seeds from 1000. "evaluation": willow, warehouse, intel
// and aces (held out of tuning entirely); seeds from 7000000 (run only to report). "slice": the
// evaluation's buildings, seeds from 300000, for the test in make test. Unknown names: false.
bool suiteSet(const std::string& name, SuiteSet* set);

struct Outcome {
  bool error = false;   // the aligner returned an error Status
  std::string message;  // its message, or the aligner's reason
  bool accepted = false;
  bool right = false;       // has_truth only
  double max_error_m = -1;  // largest displacement of a known second-map cell (has_truth)
  double rotation_error_deg = -1;
  double seconds = 0.0;  // CPU time of the alignment (the machine may be shared)
  core::AlignmentResult result;
};

// Aligns one trial (align, or alignLocal when it has a prior) and judges it.
Outcome runTrial(const Trial& trial, const core::MapAligner& aligner);

// Largest displacement (m) over the known cells of `second` between two transforms.
double maxDisplacement(const core::TriStateGrid& second, const core::Pose2& a,
                       const core::Pose2& b);

// Counts of one row of the table.
struct RowCounts {
  int trials = 0;
  int right_accepted = 0;
  int wrong_accepted = 0;
  int refused = 0;
  int right_refused = 0;  // right but refused (has_truth)
  int errors = 0;
  std::vector<double> seconds;
  void add(const Trial& trial, const Outcome& outcome);
};

// The suite's table: one row per case, per case and building, per negative kind.
struct SuiteTable {
  RowCounts cases[kCaseKinds];
  std::vector<std::pair<std::string, RowCounts>> by_building[kCaseKinds];
  RowCounts negatives[kNegativeKinds];
  void add(const Trial& trial, const Outcome& outcome);
  // Markdown table (the columns plus refused and time).
  std::string markdown() const;
};

// One CSV line per trial (header with header = true).
std::string csvHeader();
std::string csvLine(const Trial& trial, const Outcome& outcome);

}  // namespace deltamap::tools::align_suite
