#include "core/alignment/delta_map_renderer.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

TimeMapOptions observedMaskOptions(double recency_forgetting_time_s) {
  TimeMapOptions o;
  o.initial_value = 0.0;
  if (recency_forgetting_time_s > 0.0) o.forgetting_time_s = recency_forgetting_time_s;
  return o;
}

}  // namespace

Status DeltaMapRendererOptions::validate() const {
  if (!std::isfinite(max_range_m) || max_range_m <= 0.0) {
    return invalidArgument("delta_map.max_range_m must be a positive finite number of metres");
  }
  if (!(recency_forgetting_time_s >= 0.0) || !std::isfinite(recency_forgetting_time_s)) {
    return invalidArgument("delta_map.recency_forgetting_time_s must be finite and >= 0");
  }
  Status s = insertion.validate();
  if (!s) return s;
  return occupancy.validate();
}

DeltaMapRenderer::DeltaMapRenderer(const GridGeometry& map_geometry,
                                   const DeltaMapRendererOptions& options)
    : geometry_(map_geometry),
      options_(options),
      delta_map_(map_geometry, options.occupancy),
      observed_(map_geometry, observedMaskOptions(options.recency_forgetting_time_s)),
      inserter_(map_geometry, options.insertion) {
  DELTAMAP_CHECK(options_.validate().isOk());
}

void DeltaMapRenderer::clearWindow() {
  for (int cy = window_.y0; cy < window_.y1; ++cy) {
    for (int cx = window_.x0; cx < window_.x1; ++cx) {
      const std::int64_t i = geometry_.linear({cx, cy});
      delta_map_.setLogOdds(i, 0);
      observed_.setValue(i, 0.0);
    }
  }
  window_ = CellWindow{0, 0, 0, 0};
  inserter_.clearDirty();
}

void DeltaMapRenderer::insert(const Pose2& T_map_robot, const Pose2& T_robot_laser,
                              const Scan& scan, bool first) {
  if (options_.recency_forgetting_time_s > 0.0) {
    if (!first && scan.stamp_us > last_stamp_us_) {
      observed_.step(static_cast<double>(scan.stamp_us - last_stamp_us_) * 1e-6);
    }
    if (first || scan.stamp_us > last_stamp_us_) last_stamp_us_ = scan.stamp_us;
  }
  const Pose2 T_map_laser = T_map_robot.compose(T_robot_laser);
  const int beams = std::min(std::max(scan.beam_count, 0), kMaxBeams);
  bool far = false;
  for (int i = 0; i < beams && !far; ++i) {
    far = scan.hasReturn(i) && scan.ranges_m[static_cast<std::size_t>(i)] > options_.max_range_m;
  }
  if (!far) {
    inserter_.insert(T_map_laser, scan, &delta_map_, &observed_);
    return;
  }
  clipped_ = scan;
  for (int i = 0; i < beams; ++i) {
    const std::size_t k = static_cast<std::size_t>(i);
    if (scan.hasReturn(i) && scan.ranges_m[k] > options_.max_range_m) {
      clipped_.flags[k] = kBeamOverflow;
      clipped_.ranges_m[k] = static_cast<float>(scan.range_max_m);
    }
  }
  inserter_.insert(T_map_laser, clipped_, &delta_map_, &observed_);
}

void DeltaMapRenderer::render(const ScanGraphAligner& aligner) {
  clearWindow();
  for (int i = 0; i < aligner.size(); ++i) {
    insert(aligner.alignedPose(i), aligner.options().T_robot_laser, aligner.scan(i), i == 0);
  }
  window_ = inserter_.dirtyWindow();
}

void DeltaMapRenderer::render(const Pose2* T_map_robot, const Scan* scans, int count,
                              const Pose2& T_robot_laser) {
  clearWindow();
  for (int i = 0; i < count; ++i) insert(T_map_robot[i], T_robot_laser, scans[i], i == 0);
  window_ = inserter_.dirtyWindow();
}

void DeltaMapRenderer::toTriState(TriStateGrid* out) const {
  out->geometry = geometry_;
  if (out->cells.size() != static_cast<std::size_t>(geometry_.cellCount())) {
    out->cells.resize(static_cast<std::size_t>(geometry_.cellCount()));
  }
  std::fill(out->cells.begin(), out->cells.end(), static_cast<std::uint8_t>(CellState::kUnknown));
  for (int cy = window_.y0; cy < window_.y1; ++cy) {
    for (int cx = window_.x0; cx < window_.x1; ++cx) {
      const std::int64_t i = geometry_.linear({cx, cy});
      if (observed(i))
        out->cells[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(delta_map_.state(i));
    }
  }
}

std::int64_t DeltaMapRenderer::observedCellCount() const {
  std::int64_t n = 0;
  for (int cy = window_.y0; cy < window_.y1; ++cy) {
    for (int cx = window_.x0; cx < window_.x1; ++cx) {
      if (observed(geometry_.linear({cx, cy}))) ++n;
    }
  }
  return n;
}

}  // namespace deltamap::core
