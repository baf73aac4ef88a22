#include "core/grid/time_map.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
// exp(-x) is 0 in double precision beyond this; such stamps become +inf at renormalisation so
// stamps stay bounded.
constexpr double kZeroBeyond = 800.0;

}  // namespace

Status TimeMapOptions::validate() const {
  std::ostringstream s;
  if (!std::isfinite(forgetting_time_s) || forgetting_time_s <= 0.0) {
    s << "time-map forgetting_time_s must be positive and finite, got " << forgetting_time_s;
    return invalidArgument(s.str());
  }
  if (!(initial_value >= 0.0 && initial_value <= 1.0)) {
    s << "time-map initial_value must lie in [0, 1], got " << initial_value;
    return invalidArgument(s.str());
  }
  if (!(max_step_fraction > 0.0 && max_step_fraction < 1.0)) {
    s << "time-map max_step_fraction must lie in (0, 1), got " << max_step_fraction;
    return invalidArgument(s.str());
  }
  if (!(renormalize_below >= 1.0e-3 && renormalize_below <= 1.0e6)) {
    s << "time-map renormalize_below must lie in [1e-3, 1e6], got " << renormalize_below;
    return invalidArgument(s.str());
  }
  return Status::ok();
}

TimeMap::TimeMap(const GridGeometry& geometry, const TimeMapOptions& options)
    : geometry_(geometry), options_(options) {
  DELTAMAP_CHECK(options_.validate().isOk());
  DELTAMAP_CHECK(geometry_.cellCount() > 0);
  const double initial_stamp =
      options_.initial_value > 0.0 ? -std::log(options_.initial_value) : kInfinity;
  stamps_.assign(static_cast<std::size_t>(geometry_.cellCount()), initial_stamp);
}

void TimeMap::step(double dt_s) {
  if (!std::isfinite(dt_s) || dt_s < 0.0) {
    ++rejected_steps_;
    return;
  }
  const double max_dt_s = options_.max_step_fraction * options_.forgetting_time_s;
  if (dt_s > max_dt_s) {
    dt_s = max_dt_s;
    ++clamped_steps_;
  }
  accumulator_ += std::log1p(-dt_s / options_.forgetting_time_s);
  if (accumulator_ < -options_.renormalize_below) renormalize();
}

void TimeMap::renormalize() {
  const double g = accumulator_;
  for (double& s : stamps_) {
    const double shifted = s - g;  // >= 0 (stamps are never below G); +inf stays +inf
    s = shifted > kZeroBeyond ? kInfinity : shifted;
  }
  accumulator_ = 0.0;
  ++renormalizations_;
}

void TimeMap::setValue(std::int64_t index, double value) {
  if (!(value > 0.0)) {  // 0, negative or NaN: never observed
    stamps_[index] = kInfinity;
  } else if (value >= 1.0) {
    stamps_[index] = accumulator_;
  } else {
    stamps_[index] = accumulator_ - std::log(value);
  }
}

double TimeMap::value(std::int64_t index) const { return std::exp(accumulator_ - stamps_[index]); }

bool TimeMap::windowInside(const CellWindow& window) const {
  return window.x0 >= 0 && window.y0 >= 0 && window.x1 <= geometry_.width() &&
         window.y1 <= geometry_.height() && window.x0 <= window.x1 && window.y0 <= window.y1;
}

void TimeMap::exportQuantized(const CellWindow& window, std::uint8_t* out) const {
  DELTAMAP_CHECK(windowInside(window));
  const int w = geometry_.width();
  for (int y = window.y0; y < window.y1; ++y) {
    const double* row = stamps_.data() + static_cast<std::int64_t>(y) * w;
    for (int x = window.x0; x < window.x1; ++x) {
      const double v = std::exp(accumulator_ - row[x]);
      *out++ = static_cast<std::uint8_t>(std::min(255.0, v * 255.0 + 0.5));
    }
  }
}

void TimeMap::importQuantized(const CellWindow& window, const std::uint8_t* in) {
  DELTAMAP_CHECK(windowInside(window));
  const int w = geometry_.width();
  for (int y = window.y0; y < window.y1; ++y) {
    const std::int64_t row = static_cast<std::int64_t>(y) * w;
    for (int x = window.x0; x < window.x1; ++x) setValue(row + x, *in++ / 255.0);
  }
}

}  // namespace deltamap::core
