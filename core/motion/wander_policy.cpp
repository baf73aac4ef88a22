#include "core/motion/wander_policy.h"

#include <algorithm>
#include <cmath>

namespace deltamap::core {
namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
}

Status WanderOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(cruise_v_mps) || !positive(turn_w_radps) || !positive(stop_distance_m) ||
      !positive(avoid_distance_m) || !positive(front_half_angle_deg) ||
      !positive(wander_change_s) || !positive(scan_period_s)) {
    return invalidArgument("wander brain options must all be positive");
  }
  if (avoid_distance_m <= stop_distance_m) {
    return invalidArgument("wander: avoid_distance_m must exceed stop_distance_m");
  }
  return Status::ok();
}

WanderPolicy::WanderPolicy(const WanderOptions& options, std::uint64_t seed)
    : options_(options), random_(seed ^ 0x3a9d3ULL) {}

int WanderPolicy::scansFor(int tenths_of_second) const {
  return std::max(1,
                  static_cast<int>(std::lround(0.1 * tenths_of_second / options_.scan_period_s)));
}

void WanderPolicy::onStall() { stall_escape_ = scansFor(10); }

void WanderPolicy::onScan(const Scan& scan) {
  const double half = options_.front_half_angle_deg * kDegToRad;
  double front = scan.range_max_m, left_sum = 0.0, right_sum = 0.0;
  for (int i = 0; i < scan.beam_count; ++i) {
    if (scan.flags[i] & (kBeamInvalid | kBeamDazzle)) continue;
    const double r = scan.hasReturn(i) ? scan.ranges_m[i] : scan.range_max_m;
    const double a = scan.angle(i);
    if (std::abs(a) <= half) front = std::min(front, r);
    if (a > 0.0) left_sum += std::min(r, 4.0);
    if (a < 0.0) right_sum += std::min(r, 4.0);
  }

  if (stall_escape_ > 0) {
    // Blocked: back off only when the way ahead is blocked too (the laser cannot see behind,
    // and whatever stopped us may be there), otherwise creep forward away from it.
    --stall_escape_;
    v_ = front < options_.stop_distance_m ? -0.15 : 0.15;
    w_ = turn_sign_ * options_.turn_w_radps;
    return;
  }
  const bool obstacle = front < options_.avoid_distance_m;
  if (!obstacle) {
    // Pick the turning side afresh next time something comes up.
    turn_sign_ = left_sum >= right_sum ? 1 : -1;
    if (nudge_scans_ > 0) {
      --nudge_scans_;
    } else if (random_.uniform() < options_.scan_period_s / options_.wander_change_s) {
      nudge_w_ = (random_.uniform() * 2.0 - 1.0) * 0.5 * options_.turn_w_radps;
      nudge_scans_ = scansFor(5 + static_cast<int>(random_.below(20)));
    } else {
      nudge_w_ = 0.0;
    }
    v_ = options_.cruise_v_mps;
    w_ = nudge_w_;
    return;
  }
  if (front < options_.stop_distance_m) {
    v_ = 0.0;
    w_ = turn_sign_ * options_.turn_w_radps;
    return;
  }
  const double k =
      (front - options_.stop_distance_m) / (options_.avoid_distance_m - options_.stop_distance_m);
  v_ = options_.cruise_v_mps * std::clamp(k, 0.2, 1.0);
  w_ = turn_sign_ * options_.turn_w_radps;
}

}  // namespace deltamap::core
