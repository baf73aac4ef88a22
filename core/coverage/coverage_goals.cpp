#include "core/coverage/coverage_goals.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/common/check.h"

namespace deltamap::core {

Status CoverageGoalsOptions::validate() const {
  if (!(std::isfinite(reliability_threshold) && reliability_threshold > 0.0 &&
        reliability_threshold <= 1.0)) {
    return invalidArgument("reliability_threshold must be in (0, 1]");
  }
  if (opening_radius_cells < 0 || opening_radius_cells > 10) {
    return invalidArgument("opening_radius_cells must be in 0..10");
  }
  if (!(std::isfinite(min_goal_separation_m) && min_goal_separation_m >= 0.0)) {
    return invalidArgument("min_goal_separation_m must be >= 0");
  }
  if (goals_per_robot < 1 || goals_per_robot > 16) {
    return invalidArgument("goals_per_robot must be in 1..16");
  }
  if (!(threshold_quantile >= 0.0 && threshold_quantile < 1.0) ||
      !(max_threshold >= reliability_threshold && max_threshold <= 1.0)) {
    return invalidArgument(
        "threshold_quantile in [0, 1), max_threshold in [reliability_threshold, 1]");
  }
  if (!(std::isfinite(goal_snap_m) && goal_snap_m >= 0.0)) {
    return invalidArgument("goal_snap_m must be >= 0");
  }
  if (!(std::isfinite(stale_window_m) && stale_window_m >= 0.0)) {
    return invalidArgument("stale_window_m must be >= 0");
  }
  return Status::ok();
}

CoverageGoals::CoverageGoals(const GridGeometry& geometry, const CoverageGoalsOptions& options)
    : geometry_(geometry), options_(options), thinning_(geometry.height(), geometry.width()) {
  DELTAMAP_CHECK(options.validate().isOk());
  const int w = geometry.width(), h = geometry.height();
  low_.create(h, w, CV_8UC1);
  opened_.create(h, w, CV_8UC1);
  skeleton_.create(h, w, CV_8UC1);
  stale_.create(h, w, CV_32FC1);
  integral_.create(h + 1, w + 1, CV_64FC1);
  blocked_.create(h, w, CV_8UC1);
  values_.reserve(static_cast<std::size_t>(geometry.cellCount()));
  const int k = 2 * options.opening_radius_cells + 1;
  kernel_ = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k));
  candidates_.reserve(static_cast<std::size_t>(geometry.cellCount() / 4 + 16));
}

void CoverageGoals::freeCells(const OccupancyGrid& map, std::vector<std::uint8_t>* out) {
  out->resize(static_cast<std::size_t>(map.geometry().cellCount()));
  for (std::int64_t i = 0; i < map.geometry().cellCount(); ++i) {
    (*out)[static_cast<std::size_t>(i)] = map.state(i) == CellState::kFree ? 1 : 0;
  }
}

Result<int> CoverageGoals::compute(const TimeMap& time_map, const std::uint8_t* free_cells,
                                   const std::uint8_t* traversable, int max_goals,
                                   const double* exclude, int exclude_count,
                                   std::vector<CoverageGoal>* goals) {
  goals->clear();
  if (!time_map.geometry().sameAs(geometry_)) {
    return invalidArgument("coverage goals: time-map geometry differs from the map's");
  }
  if (free_cells == nullptr || traversable == nullptr || max_goals < 0 ||
      (exclude_count > 0 && exclude == nullptr)) {
    return invalidArgument("coverage goals: missing masks or negative counts");
  }
  const int w = geometry_.width(), h = geometry_.height();
  // 0. The threshold: the paper's, raised to the quantile when too little lies below it.
  float threshold = static_cast<float>(options_.reliability_threshold);
  if (options_.threshold_quantile > 0.0) {
    values_.clear();
    for (std::int64_t i = 0; i < geometry_.cellCount(); ++i) {
      if (free_cells[i]) values_.push_back(static_cast<float>(time_map.value(i)));
    }
    if (!values_.empty()) {
      const auto k = static_cast<std::size_t>(options_.threshold_quantile *
                                              static_cast<double>(values_.size()));
      std::nth_element(values_.begin(), values_.begin() + static_cast<std::ptrdiff_t>(k),
                       values_.end());
      threshold =
          std::max(threshold, std::min(values_[k], static_cast<float>(options_.max_threshold)));
    }
  }
  last_threshold_ = threshold;
  // 1. Low-reliability free space and its stale weight (1 - T).
  for (int y = 0; y < h; ++y) {
    std::uint8_t* low = low_.ptr<std::uint8_t>(y);
    float* stale = stale_.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const std::int64_t i = static_cast<std::int64_t>(y) * w + x;
      low[x] = 0;
      stale[x] = 0.0f;
      if (!free_cells[i]) continue;
      const float t = static_cast<float>(time_map.value(i));
      if (t < threshold) {
        low[x] = 255;
        stale[x] = 1.0f - t;
      }
    }
  }
  // 2. Opening, then the skeleton.
  if (options_.opening_radius_cells > 0) {
    cv::morphologyEx(low_, opened_, cv::MORPH_OPEN, kernel_);
  } else {
    low_.copyTo(opened_);
  }
  thinning_.thin(opened_, &skeleton_);
  // 3. Candidates: skeleton cells where a robot may stand, or the nearest such cell within
  // goal_snap_m, scored by the skeleton cell's value and stale mass.
  cv::integral(stale_, integral_, CV_64F);
  const int win = static_cast<int>(std::lround(options_.stale_window_m / geometry_.resolution()));
  const double snap_cells = options_.goal_snap_m / geometry_.resolution();
  bool snapping = false;
  if (snap_cells > 0.0) {
    for (int y = 0; y < h; ++y) {
      std::uint8_t* b = blocked_.ptr<std::uint8_t>(y);
      for (int x = 0; x < w; ++x)
        b[x] = traversable[static_cast<std::int64_t>(y) * w + x] ? 0 : 255;
    }
    if (cv::countNonZero(blocked_) < w * h) {
      // Labels of the nearest allowed (zero) pixel; label_cell_ maps each label to its pixel.
      cv::distanceTransform(blocked_, snap_dist_, snap_labels_, cv::DIST_L2, cv::DIST_MASK_5,
                            cv::DIST_LABEL_PIXEL);
      label_cell_.assign(static_cast<std::size_t>(w) * h + 1, -1);
      for (int y = 0; y < h; ++y) {
        const std::uint8_t* b = blocked_.ptr<std::uint8_t>(y);
        const int* l = snap_labels_.ptr<int>(y);
        for (int x = 0; x < w; ++x) {
          if (b[x] == 0) label_cell_[static_cast<std::size_t>(l[x])] = y * w + x;
        }
      }
      snapping = true;
    }
  }
  candidates_.clear();
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* sk = skeleton_.ptr<std::uint8_t>(y);
    for (int x = 0; x < w; ++x) {
      if (sk[x] == 0) continue;
      std::int64_t i = static_cast<std::int64_t>(y) * w + x;
      if (!traversable[i]) {
        if (!snapping || snap_dist_.at<float>(y, x) > snap_cells) continue;
        const std::int32_t j = label_cell_[static_cast<std::size_t>(snap_labels_.at<int>(y, x))];
        if (j < 0) continue;
        // Scored where the skeleton is, placed where the robot can go.
        const int x0 = std::max(0, x - win), x1 = std::min(w, x + win + 1);
        const int y0 = std::max(0, y - win), y1 = std::min(h, y + win + 1);
        const double mass = integral_.at<double>(y1, x1) - integral_.at<double>(y0, x1) -
                            integral_.at<double>(y1, x0) + integral_.at<double>(y0, x0);
        candidates_.push_back({static_cast<float>(time_map.value(i)), static_cast<float>(mass), j});
        continue;
      }
      const int x0 = std::max(0, x - win), x1 = std::min(w, x + win + 1);
      const int y0 = std::max(0, y - win), y1 = std::min(h, y + win + 1);
      const double mass = integral_.at<double>(y1, x1) - integral_.at<double>(y0, x1) -
                          integral_.at<double>(y1, x0) + integral_.at<double>(y0, x0);
      candidates_.push_back({static_cast<float>(time_map.value(i)), static_cast<float>(mass),
                             static_cast<std::int32_t>(i)});
    }
  }
  // 4. Least reliable first; ties (cells seen by the same scan) by stale mass, then index.
  std::sort(candidates_.begin(), candidates_.end(), [](const Candidate& a, const Candidate& b) {
    if (a.reliability != b.reliability) return a.reliability < b.reliability;
    if (a.stale_mass != b.stale_mass) return a.stale_mass > b.stale_mass;
    return a.index < b.index;
  });
  const double d2_min = options_.min_goal_separation_m * options_.min_goal_separation_m;
  for (const Candidate& c : candidates_) {
    if (static_cast<int>(goals->size()) >= max_goals) break;
    CoverageGoal g;
    g.cell = geometry_.fromLinear(c.index);
    geometry_.cellCenter(g.cell, &g.x_m, &g.y_m);
    bool far = true;
    for (const CoverageGoal& o : *goals) {
      if ((o.x_m - g.x_m) * (o.x_m - g.x_m) + (o.y_m - g.y_m) * (o.y_m - g.y_m) < d2_min) {
        far = false;
        break;
      }
    }
    for (int k = 0; far && k < exclude_count; ++k) {
      const double dx = exclude[2 * k] - g.x_m, dy = exclude[2 * k + 1] - g.y_m;
      if (dx * dx + dy * dy < d2_min) far = false;
    }
    if (!far) continue;
    g.reliability = c.reliability;
    g.stale_mass = c.stale_mass;
    goals->push_back(g);
  }
  return static_cast<int>(goals->size());
}

}  // namespace deltamap::core
