#pragma once

#include <string>
#include <vector>

#include "core/types/status.h"

namespace CLI {
class App;
}

namespace deltamap::tools {

// One run's coverage.csv (written by deltamap-sim's TeamCoverageRecorder), the columns the
// comparison uses.
struct CoverageSeries {
  std::string label;  // e.g. "coverage" or "wander"
  std::string run;    // the run folder's name ("run-100")
  std::vector<double> t_s, mean_timemap, max_age_s, p95_age_s, mean_age_s;
  long long contacts = 0;
  long long close_calls = -1;  // -1: the CSV has no such column
  double min_robot_distance_m = -1.0;
  // From coverage_<robot>.yaml when present (coverage runs): the worst over the robots.
  double max_idle_with_goals_s = -1.0;
  double max_idle_s = -1.0;
  long long goals_reached = 0;  // reached + covered on approach, summed over robots
  long long goals_abandoned = 0;
};

// Parses coverage.csv text (header line first). Errors name the missing column or bad row.
core::Result<CoverageSeries> parseCoverageCsv(const std::string& text);

// Loads every run of an output folder: DIR/coverage.csv, or DIR/run-*/coverage.csv, with the
// robots' coverage_<robot>.yaml beside them.
core::Result<std::vector<CoverageSeries>> loadCoverageRuns(const std::string& dir,
                                                           const std::string& label);

// Figures of one series over the samples at or after from_s.
struct CoverageFigures {
  int samples = 0;
  double mean_timemap = 0.0;
  double mean_max_age_s = 0.0;
  double worst_max_age_s = 0.0;
  double mean_p95_age_s = 0.0;
  double mean_age_s = 0.0;
};
CoverageFigures summarize(const CoverageSeries& s, double from_s);

// Writes PREFIX.csv (one row per run: the figures after from_s, contacts, idle) and PREFIX.png
// (the largest age and the mean team time-map value over time, one line per run, coloured by
// label), and prints a table. Errors: no series, unwritable files.
core::Status writeComparison(const std::vector<CoverageSeries>& series, double from_s,
                             const std::string& prefix);

// Adds the `compare` subcommand to the tool.
void addCompareCommand(CLI::App& app);

}  // namespace deltamap::tools
