#include "tools/deltamap_coverage/compare_runs.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace deltamap::tools {
namespace {

core::Status ioError(const std::string& m) { return core::Status(core::StatusCode::kIoError, m); }

bool readFile(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream s;
  s << in.rdbuf();
  *out = s.str();
  return true;
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream s(line);
  while (std::getline(s, cell, ',')) out.push_back(cell);
  return out;
}

// "key: value" of a flat YAML line, or false.
bool yamlNumber(const std::string& text, const std::string& key, double* value) {
  std::istringstream s(text);
  std::string line;
  while (std::getline(s, line)) {
    if (line.rfind(key + ":", 0) != 0) continue;
    try {
      *value = std::stod(line.substr(key.size() + 1));
      return true;
    } catch (...) {
      return false;
    }
  }
  return false;
}

// One panel: a series per run against time, coloured by label.
void drawPanel(cv::Mat* img, const cv::Rect& area, const std::string& title,
               const std::vector<CoverageSeries>& series,
               std::vector<double> CoverageSeries::*values,
               const std::map<std::string, cv::Scalar>& colours) {
  double t_max = 1.0, y_min = 1e300, y_max = -1e300;
  for (const CoverageSeries& s : series) {
    for (std::size_t k = 0; k < s.t_s.size(); ++k) {
      t_max = std::max(t_max, s.t_s[k]);
      y_min = std::min(y_min, (s.*values)[k]);
      y_max = std::max(y_max, (s.*values)[k]);
    }
  }
  if (y_min > y_max) return;
  y_min = std::min(y_min, 0.0);
  if (y_max - y_min < 1e-9) y_max = y_min + 1.0;
  y_max += 0.05 * (y_max - y_min);
  const int left = area.x + 75, right = area.x + area.width - 20;
  const int top = area.y + 30, bottom = area.y + area.height - 40;
  const cv::Scalar ink(40, 40, 40);
  cv::rectangle(*img, cv::Point(left, top), cv::Point(right, bottom), ink, 1);
  cv::putText(*img, title, cv::Point(left, top - 10), cv::FONT_HERSHEY_SIMPLEX, 0.55, ink, 1,
              cv::LINE_AA);
  auto X = [&](double t) { return left + static_cast<int>((right - left) * t / t_max); };
  auto Y = [&](double v) {
    return bottom - static_cast<int>((bottom - top) * (v - y_min) / (y_max - y_min));
  };
  char label[64];
  for (int k = 0; k <= 4; ++k) {
    const double v = y_min + (y_max - y_min) * k / 4.0;
    std::snprintf(label, sizeof(label), "%.3g", v);
    cv::putText(*img, label, cv::Point(area.x + 5, Y(v) + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1,
                cv::LINE_AA);
    const double t = t_max * k / 4.0;
    std::snprintf(label, sizeof(label), "%.0f s", t);
    cv::putText(*img, label, cv::Point(X(t) - 20, bottom + 18), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink,
                1, cv::LINE_AA);
  }
  for (const CoverageSeries& s : series) {
    const cv::Scalar c = colours.at(s.label);
    const std::vector<double>& v = s.*values;
    for (std::size_t k = 1; k < v.size(); ++k) {
      cv::line(*img, cv::Point(X(s.t_s[k - 1]), Y(v[k - 1])), cv::Point(X(s.t_s[k]), Y(v[k])), c, 2,
               cv::LINE_AA);
    }
  }
  int row = 0;
  for (const auto& [name, c] : colours) {
    cv::putText(*img, name, cv::Point(right - 110, top + 20 + 18 * row++), cv::FONT_HERSHEY_SIMPLEX,
                0.5, c, 1, cv::LINE_AA);
  }
}

}  // namespace

core::Result<CoverageSeries> parseCoverageCsv(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line)) return core::invalidArgument("coverage.csv: empty");
  const std::vector<std::string> header = splitCsv(line);
  auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int ct = column("t_s"), cv = column("mean_team_timemap"), cm = column("max_age_s");
  const int cp = column("p95_age_s"), ca = column("mean_age_s"), cc = column("robot_contacts");
  const int cd = column("min_robot_distance_m");
  const int cclose = column("robot_close_calls");  // optional
  for (int c : {ct, cv, cm, cp, ca, cc, cd}) {
    if (c < 0) return core::invalidArgument("coverage.csv: a column is missing in '" + line + "'");
  }
  CoverageSeries s;
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    const std::vector<std::string> f = splitCsv(line);
    if (f.size() != header.size()) {
      return core::invalidArgument("coverage.csv: row " + std::to_string(row) +
                                   " has the wrong number of fields");
    }
    try {
      s.t_s.push_back(std::stod(f[static_cast<std::size_t>(ct)]));
      s.mean_timemap.push_back(std::stod(f[static_cast<std::size_t>(cv)]));
      s.max_age_s.push_back(std::stod(f[static_cast<std::size_t>(cm)]));
      s.p95_age_s.push_back(std::stod(f[static_cast<std::size_t>(cp)]));
      s.mean_age_s.push_back(std::stod(f[static_cast<std::size_t>(ca)]));
      s.contacts = std::stoll(f[static_cast<std::size_t>(cc)]);
      if (cclose >= 0) s.close_calls = std::stoll(f[static_cast<std::size_t>(cclose)]);
      const double d = std::stod(f[static_cast<std::size_t>(cd)]);
      if (d >= 0.0 && (s.min_robot_distance_m < 0.0 || d < s.min_robot_distance_m)) {
        s.min_robot_distance_m = d;
      }
    } catch (...) {
      return core::invalidArgument("coverage.csv: row " + std::to_string(row) + " is not numeric");
    }
  }
  if (s.t_s.empty()) return core::invalidArgument("coverage.csv: no rows");
  return s;
}

core::Result<std::vector<CoverageSeries>> loadCoverageRuns(const std::string& dir,
                                                           const std::string& label) {
  namespace fs = std::filesystem;
  std::vector<fs::path> runs;
  std::error_code ec;
  if (fs::exists(fs::path(dir) / "coverage.csv", ec)) {
    runs.push_back(fs::path(dir));
  } else {
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      if (e.is_directory() && e.path().filename().string().rfind("run-", 0) == 0 &&
          fs::exists(e.path() / "coverage.csv")) {
        runs.push_back(e.path());
      }
    }
  }
  if (ec) return ioError("cannot read " + dir + ": " + ec.message());
  if (runs.empty())
    return core::Status(core::StatusCode::kNotFound, "no coverage.csv under " + dir);
  std::sort(runs.begin(), runs.end());
  std::vector<CoverageSeries> out;
  for (const fs::path& p : runs) {
    std::string text;
    if (!readFile((p / "coverage.csv").string(), &text)) {
      return ioError("cannot read " + (p / "coverage.csv").string());
    }
    auto s = parseCoverageCsv(text);
    if (!s)
      return core::invalidArgument((p / "coverage.csv").string() + ": " + s.status().message());
    s->label = label;
    s->run = p.filename().string();
    for (const auto& e : fs::directory_iterator(p, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("coverage_", 0) != 0 || name == "coverage_team.yaml" ||
          e.path().extension() != ".yaml") {
        continue;
      }
      std::string yaml;
      if (!readFile(e.path().string(), &yaml)) continue;
      double v = 0.0;
      if (yamlNumber(yaml, "max_idle_with_goals_waiting_s", &v)) {
        s->max_idle_with_goals_s = std::max(s->max_idle_with_goals_s, v);
      }
      if (yamlNumber(yaml, "max_idle_s", &v)) s->max_idle_s = std::max(s->max_idle_s, v);
      if (yamlNumber(yaml, "goals_reached", &v)) s->goals_reached += std::llround(v);
      if (yamlNumber(yaml, "goals_covered_on_approach", &v)) s->goals_reached += std::llround(v);
      if (yamlNumber(yaml, "goals_abandoned", &v)) s->goals_abandoned += std::llround(v);
    }
    out.push_back(std::move(*s));
  }
  return out;
}

CoverageFigures summarize(const CoverageSeries& s, double from_s) {
  CoverageFigures f;
  for (std::size_t k = 0; k < s.t_s.size(); ++k) {
    if (s.t_s[k] < from_s) continue;
    ++f.samples;
    f.mean_timemap += s.mean_timemap[k];
    f.mean_max_age_s += s.max_age_s[k];
    f.worst_max_age_s = std::max(f.worst_max_age_s, s.max_age_s[k]);
    f.mean_p95_age_s += s.p95_age_s[k];
    f.mean_age_s += s.mean_age_s[k];
  }
  if (f.samples > 0) {
    f.mean_timemap /= f.samples;
    f.mean_max_age_s /= f.samples;
    f.mean_p95_age_s /= f.samples;
    f.mean_age_s /= f.samples;
  }
  return f;
}

core::Status writeComparison(const std::vector<CoverageSeries>& series, double from_s,
                             const std::string& prefix) {
  if (series.empty()) return core::invalidArgument("compare: no runs");
  std::string csv =
      "label,run,samples_from_s,samples,mean_team_timemap,mean_max_age_s,worst_max_age_s,"
      "mean_p95_age_s,mean_age_s,robot_contacts,robot_close_calls,min_robot_distance_m,max_idle_s,"
      "max_idle_with_goals_waiting_s,goals_reached,goals_abandoned\n";
  std::printf("%-10s %-9s %8s %12s %12s %12s %10s %9s %10s\n", "label", "run", "samples", "mean T",
              "max age [s]", "worst [s]", "p95 [s]", "contacts", "idle* [s]");
  char line[512];
  for (const CoverageSeries& s : series) {
    const CoverageFigures f = summarize(s, from_s);
    std::snprintf(line, sizeof(line),
                  "%s,%s,%.0f,%d,%.5f,%.1f,%.1f,%.1f,%.1f,%lld,%lld,%.3f,%.1f,%.1f,%lld,%lld\n",
                  s.label.c_str(), s.run.c_str(), from_s, f.samples, f.mean_timemap,
                  f.mean_max_age_s, f.worst_max_age_s, f.mean_p95_age_s, f.mean_age_s, s.contacts,
                  s.close_calls, s.min_robot_distance_m, s.max_idle_s, s.max_idle_with_goals_s,
                  s.goals_reached, s.goals_abandoned);
    csv += line;
    std::printf("%-10s %-9s %8d %12.4f %12.1f %12.1f %10.1f %9lld %10.1f\n", s.label.c_str(),
                s.run.c_str(), f.samples, f.mean_timemap, f.mean_max_age_s, f.worst_max_age_s,
                f.mean_p95_age_s, s.contacts, s.max_idle_with_goals_s);
  }
  std::printf(
      "(figures over samples at t >= %.0f s; idle*: longest wait without a goal while the "
      "robot's own time-map had unheld goals, -1 without coverage)\n",
      from_s);
  {
    std::FILE* f = std::fopen((prefix + ".csv").c_str(), "wb");
    if (f == nullptr) return ioError("cannot open " + prefix + ".csv");
    const bool ok = std::fwrite(csv.data(), 1, csv.size(), f) == csv.size();
    if (std::fclose(f) != 0 || !ok) return ioError("cannot write " + prefix + ".csv");
  }
  std::map<std::string, cv::Scalar> colours;
  const cv::Scalar palette[] = {{30, 30, 200}, {200, 120, 30}, {40, 150, 40}, {150, 40, 150}};
  for (const CoverageSeries& s : series) {
    if (colours.count(s.label) == 0) {
      colours[s.label] = palette[colours.size() % 4];
    }
  }
  cv::Mat img(700, 1000, CV_8UC3, cv::Scalar(255, 255, 255));
  drawPanel(&img, cv::Rect(0, 0, 1000, 350),
            "largest time since any free cell was last seen [s] (team, true laser rays)", series,
            &CoverageSeries::max_age_s, colours);
  drawPanel(&img, cv::Rect(0, 350, 1000, 350), "mean time-map value over free space (team)", series,
            &CoverageSeries::mean_timemap, colours);
  try {
    if (!cv::imwrite(prefix + ".png", img)) return ioError("cannot write " + prefix + ".png");
  } catch (const cv::Exception& e) {
    return ioError("cannot write " + prefix + ".png: " + e.what());
  }
  return core::Status::ok();
}

void addCompareCommand(CLI::App& app) {
  struct Args {
    std::vector<std::string> runs;
    std::string out = "coverage-comparison";
    double from_s = 600.0;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "compare", "compare deltamap-sim runs' coverage.csv (e.g. coverage + auction vs wander)");
  cmd->add_option("--run", args->runs, "LABEL=DIR, a deltamap-sim output folder (repeat)")
      ->required();
  cmd->add_option("--out", args->out, "prefix of the .csv and .png written")->capture_default_str();
  cmd->add_option("--from", args->from_s, "figures over samples from this time [s] (warm-up)")
      ->capture_default_str();
  cmd->callback([args]() {
    std::vector<CoverageSeries> all;
    for (const std::string& r : args->runs) {
      const auto eq = r.find('=');
      if (eq == std::string::npos || eq == 0) {
        std::fprintf(stderr, "deltamap-coverage: --run wants LABEL=DIR, got '%s'\n", r.c_str());
        std::exit(1);
      }
      auto series = loadCoverageRuns(r.substr(eq + 1), r.substr(0, eq));
      if (!series) {
        std::fprintf(stderr, "deltamap-coverage: %s\n", series.status().message().c_str());
        std::exit(1);
      }
      all.insert(all.end(), series->begin(), series->end());
    }
    const core::Status s = writeComparison(all, args->from_s, args->out);
    if (!s) {
      std::fprintf(stderr, "deltamap-coverage: %s\n", s.message().c_str());
      std::exit(1);
    }
    std::printf("wrote %s.csv and %s.png\n", args->out.c_str(), args->out.c_str());
    std::exit(0);
  });
}

}  // namespace deltamap::tools
