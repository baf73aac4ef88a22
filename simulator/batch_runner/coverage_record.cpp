#include "simulator/batch_runner/coverage_record.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace deltamap::sim {
namespace {

// The scenario's time-map, never renormalised (the ages and the since-freed test read the raw
// stamps; at C_t = 600 s that would take 6e8 s).
core::TimeMapOptions neverRenormalised(core::TimeMapOptions o) {
  o.renormalize_below = 1.0e6;
  return o;
}

core::ScanInsertionOptions raysOnly() {
  core::ScanInsertionOptions o;
  o.update_occupancy = false;
  return o;
}

}  // namespace

TeamCoverageRecorder::TeamCoverageRecorder(const core::GridGeometry& geometry,
                                           const core::TimeMapOptions& time_map, int robot_count,
                                           double robot_radius_m)
    : time_map_(geometry, neverRenormalised(time_map)),
      inserter_(geometry, raysOnly()),
      robots_(robot_count),
      contact_m_(2.0 * robot_radius_m + 0.005),
      close_m_(2.0 * robot_radius_m + 0.10) {
  touching_.assign(static_cast<std::size_t>(robot_count * robot_count), 0);
  close_.assign(static_cast<std::size_t>(robot_count * robot_count), 0);
  ages_.reserve(static_cast<std::size_t>(geometry.cellCount()));
  free_since_s_.assign(static_cast<std::size_t>(geometry.cellCount()), 0.0f);
  g_since_.assign(static_cast<std::size_t>(geometry.cellCount()), 0.0);
  csv_ =
      "t_s,observable_free_cells,mean_team_timemap,mean_age_s,p50_age_s,p95_age_s,p99_age_s,max_"
      "age_s,"
      "never_seen_cells,mean_robot_timemap,min_robot_distance_m,robot_contacts,robot_close_calls\n";
}

void TeamCoverageRecorder::onScan(const core::Pose2& T_world_laser, const core::Scan& scan,
                                  core::TimestampUs now_us) {
  if (now_us > last_us_) {
    time_map_.step(core::usToSeconds(now_us - last_us_));
    last_us_ = now_us;
  }
  inserter_.insert(T_world_laser, scan, nullptr, &time_map_);
}

void TeamCoverageRecorder::onWorldChange(const core::CellWindow& window, core::TimestampUs now_us) {
  const core::GridGeometry& g = time_map_.geometry();
  if (now_us > last_us_) {
    time_map_.step(core::usToSeconds(now_us - last_us_));
    last_us_ = now_us;
  }
  const auto t = static_cast<float>(core::usToSeconds(now_us));
  const double accumulator = time_map_.accumulator();
  for (int cy = std::max(0, window.y0); cy < std::min(g.height(), window.y1); ++cy) {
    for (int cx = std::max(0, window.x0); cx < std::min(g.width(), window.x1); ++cx) {
      const auto i = static_cast<std::size_t>(g.linear({cx, cy}));
      free_since_s_[i] = t;
      g_since_[i] = accumulator;
    }
  }
}

void TeamCoverageRecorder::onStep(const core::Pose2* poses, int count) {
  poses_.assign(poses, poses + count);
  for (int a = 0; a < count; ++a) {
    for (int b = a + 1; b < count; ++b) {
      const double d = std::hypot(poses[a].x_m - poses[b].x_m, poses[a].y_m - poses[b].y_m);
      min_distance_m_ = std::min(min_distance_m_, d);
      min_distance_window_m_ = std::min(min_distance_window_m_, d);
      std::uint8_t& t = touching_[static_cast<std::size_t>(a * robots_ + b)];
      const bool now = d <= contact_m_;
      if (now && !t) ++contacts_;
      t = now ? 1 : 0;
      std::uint8_t& c = close_[static_cast<std::size_t>(a * robots_ + b)];
      const bool near = d < close_m_;
      if (near && !c) ++close_calls_;
      c = near ? 1 : 0;
    }
  }
}

void TeamCoverageRecorder::sample(core::TimestampUs now_us, const core::TriStateGrid& truth,
                                  const std::vector<const core::TimeMap*>& robot_time_maps) {
  const double t_s = core::usToSeconds(now_us);
  // Bring the team time-map to now (no scan may have come this very step).
  if (now_us > last_us_) {
    time_map_.step(core::usToSeconds(now_us - last_us_));
    last_us_ = now_us;
  }
  const double g = time_map_.accumulator();
  const double* stamps = time_map_.stamps();
  const double c = time_map_.options().forgetting_time_s;
  const auto kFree = static_cast<std::uint8_t>(core::CellState::kFree);
  // Free space the robots can reach with their eyes: the free components they are in.
  const core::GridGeometry& geo = truth.geometry;
  cv::Mat free_mask(geo.height(), geo.width(), CV_8UC1);
  for (std::size_t i = 0; i < truth.cells.size(); ++i) free_mask.data[i] = truth.cells[i] == kFree;
  cv::Mat labels;
  cv::connectedComponents(free_mask, labels, 8, CV_32S);
  std::vector<int> seen_labels;
  for (const core::Pose2& p : poses_) {
    const core::CellIndex c = geo.worldToCell(p.x_m, p.y_m);
    if (!geo.contains(c)) continue;
    const int label = labels.at<int>(c.cy, c.cx);
    if (label > 0) seen_labels.push_back(label);
  }
  const int* label_of = labels.ptr<int>(0);
  cell_age_.assign(truth.cells.size(), -1.0f);
  never_.assign(truth.cells.size(), 0);
  last_sample_s_ = t_s;
  ages_.clear();
  double value_sum = 0.0, age_sum = 0.0, robot_sum = 0.0;
  std::int64_t never = 0, robot_n = 0;
  for (std::size_t i = 0; i < truth.cells.size(); ++i) {
    if (truth.cells[i] != kFree) continue;
    if (!seen_labels.empty() &&
        std::find(seen_labels.begin(), seen_labels.end(), label_of[i]) == seen_labels.end()) {
      continue;
    }
    const double log_value = g - stamps[i];  // log of the cell's time-map value, <= 0
    value_sum += std::exp(log_value);
    // Time since last seen, or since the cell became free if no ray has seen it free yet.
    const double free_for = t_s - static_cast<double>(free_since_s_[i]);
    const double age = std::min(free_for, std::max(0.0, -log_value * c));
    age_sum += age;
    ages_.push_back(static_cast<float>(age));
    cell_age_[i] = static_cast<float>(age);
    // Not seen since it became free (or since the start: M0 counts as seen at t = 0): no ray
    // has set its stamp below the accumulator of that moment.
    if (stamps[i] > g_since_[i]) {
      ++never;
      never_[i] = 1;
    }
    for (const core::TimeMap* tm : robot_time_maps) {
      if (tm == nullptr) continue;
      robot_sum += tm->value(static_cast<std::int64_t>(i));
      ++robot_n;
    }
  }
  const std::size_t n = ages_.size();
  auto percentile = [&](double p) {
    if (n == 0) return 0.0;
    const std::size_t k = std::min(n - 1, static_cast<std::size_t>(p * static_cast<double>(n)));
    std::nth_element(ages_.begin(), ages_.begin() + static_cast<std::ptrdiff_t>(k), ages_.end());
    return static_cast<double>(ages_[k]);
  };
  const double p50 = percentile(0.50), p95 = percentile(0.95), p99 = percentile(0.99);
  const double max_age =
      n > 0 ? static_cast<double>(*std::max_element(ages_.begin(), ages_.end())) : 0.0;
  const double mean_value = n > 0 ? value_sum / static_cast<double>(n) : 0.0;
  const double mean_age = n > 0 ? age_sum / static_cast<double>(n) : 0.0;
  char line[320];
  std::snprintf(line, sizeof(line),
                "%.1f,%zu,%.5f,%.2f,%.2f,%.2f,%.2f,%.2f,%lld,%.5f,%.3f,%lld,%lld\n", t_s, n,
                mean_value, mean_age, p50, p95, p99, max_age, static_cast<long long>(never),
                robot_n > 0 ? robot_sum / static_cast<double>(robot_n) : -1.0,
                min_distance_window_m_ < 1e8 ? min_distance_window_m_ : -1.0,
                static_cast<long long>(contacts_), static_cast<long long>(close_calls_));
  csv_ += line;
  rows_.push_back({t_s, mean_value, max_age, p95, mean_age, never});
  min_distance_window_m_ = 1e9;
}

cv::Mat TeamCoverageRecorder::ageImage(const core::TriStateGrid& truth, double age_scale_s) const {
  const core::GridGeometry& g = truth.geometry;
  cv::Mat img(g.height(), g.width(), CV_8UC3, cv::Scalar(120, 120, 120));
  if (cell_age_.size() != truth.cells.size()) return img;
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      const std::size_t i = static_cast<std::size_t>(g.linear({cx, cy}));
      cv::Vec3b& p = img.at<cv::Vec3b>(g.height() - 1 - cy, cx);
      if (truth.cells[i] == static_cast<std::uint8_t>(core::CellState::kOccupied)) {
        p = cv::Vec3b(40, 40, 40);
        continue;
      }
      const float age = cell_age_[i];
      if (age < 0.0f) continue;
      if (never_[i]) {
        p = cv::Vec3b(200, 60, 0);  // not seen since it became free (blue)
        continue;
      }
      // White -> yellow -> red -> black with age.
      const double k = std::clamp(age / age_scale_s, 0.0, 1.0);
      const auto ramp = [](double v) { return static_cast<std::uint8_t>(std::lround(255.0 * v)); };
      const double r = k < 0.66 ? 1.0 : 1.0 - (k - 0.66) / 0.34;
      const double gch = k < 0.33 ? 1.0 : std::max(0.0, 1.0 - (k - 0.33) / 0.33);
      const double b = std::max(0.0, 1.0 - k / 0.33);
      p = cv::Vec3b(ramp(b), ramp(gch), ramp(r));
    }
  }
  return img;
}

std::string TeamCoverageRecorder::summaryYaml(double warmup_s) const {
  auto summarize = [&](double from_s, const char* name) {
    double value = 0.0, max_age = 0.0, p95 = 0.0, age = 0.0, worst = 0.0;
    int k = 0;
    for (const Row& r : rows_) {
      if (r.t_s < from_s) continue;
      value += r.mean_value;
      max_age += r.max_age_s;
      p95 += r.p95_age_s;
      age += r.mean_age_s;
      worst = std::max(worst, r.max_age_s);
      ++k;
    }
    char text[512];
    std::snprintf(text, sizeof(text),
                  "%s:\n  from_s: %.0f\n  samples: %d\n  mean_team_timemap: %.5f\n"
                  "  mean_max_age_s: %.1f\n  worst_max_age_s: %.1f\n  mean_p95_age_s: %.1f\n"
                  "  mean_age_s: %.1f\n",
                  name, from_s, k, k > 0 ? value / k : 0.0, k > 0 ? max_age / k : 0.0, worst,
                  k > 0 ? p95 / k : 0.0, k > 0 ? age / k : 0.0);
    return std::string(text);
  };
  std::string out = summarize(0.0, "all_samples");
  out += summarize(warmup_s, "after_warmup");
  char text[256];
  const Row* last = rows_.empty() ? nullptr : &rows_.back();
  std::snprintf(text, sizeof(text),
                "final:\n  t_s: %.1f\n  mean_team_timemap: %.5f\n  max_age_s: %.1f\n"
                "  never_seen_cells: %lld\nrobot_contacts: %lld\nrobot_close_calls: %lld\n"
                "min_robot_distance_m: %.3f\n",
                last ? last->t_s : 0.0, last ? last->mean_value : 0.0, last ? last->max_age_s : 0.0,
                static_cast<long long>(last ? last->never_seen : 0),
                static_cast<long long>(contacts_), static_cast<long long>(close_calls_),
                min_distance_m_ < 1e8 ? min_distance_m_ : -1.0);
  return out + text;
}

}  // namespace deltamap::sim
