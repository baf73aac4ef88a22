#include "core/scan/change_detector.h"

#include <cmath>

#include "core/grid/ray_tracer.h"

namespace deltamap::core {

Status ChangeDetectorOptions::validate() const {
  auto finiteNonNeg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!finiteNonNeg(abs_tolerance_m) || !finiteNonNeg(rel_tolerance)) {
    return invalidArgument("change_detector tolerances must be finite and >= 0");
  }
  if (beam_stride < 1 || beam_stride > 16) {
    return invalidArgument("change_detector.beam_stride must be in [1, 16]");
  }
  if (min_run_beams < 1 || min_run_beams > kMaxBeams) {
    return invalidArgument("change_detector.min_run_beams must be in [1, 401]");
  }
  if (!std::isfinite(max_compare_range_m) || max_compare_range_m <= 0.0) {
    return invalidArgument("change_detector.max_compare_range_m must be > 0");
  }
  if (!std::isfinite(alpha) || alpha <= 0.0 || alpha > 1.0) {
    return invalidArgument("change_detector.alpha must be in (0, 1]");
  }
  if (!std::isfinite(q_on) || !std::isfinite(q_off) || q_off < 0.0 || q_on <= q_off || q_on > 1.0) {
    return invalidArgument("change_detector needs 0 <= q_off < q_on <= 1");
  }
  if (min_compared_beams < 1) return invalidArgument("change_detector.min_compared_beams >= 1");
  if (!std::isfinite(max_incidence_rad) || max_incidence_rad <= 0.0 ||
      max_incidence_rad >= 1.5708) {
    return invalidArgument("change_detector.max_incidence_rad must be in (0, pi/2)");
  }
  return Status::ok();
}

ChangeDetector::ChangeDetector(const ChangeDetectorOptions& options) : options_(options) {}

void ChangeDetector::reset() {
  average_ = 0.0;
  changing_ = false;
  last_ = ScanDiscrepancy();
  verdicts_.fill(0);
}

bool ChangeDetector::update(const OccupancyGrid& map, const Pose2& T_world_laser,
                            const Scan& scan) {
  verdicts_.fill(0);
  raw_.fill(0);
  last_ = ScanDiscrepancy();
  if (!T_world_laser.isFinite() || scan.beam_count <= 0 || scan.beam_count > kMaxBeams) {
    return changing_;
  }
  const double max_range = std::min(options_.max_compare_range_m, scan.range_max_m);
  const int stride = options_.beam_stride;
  // Expected ranges first (the grazing test needs the neighbours').
  for (int i = 0; i < scan.beam_count; i += stride) {
    const double angle = T_world_laser.theta_rad + scan.angle(i);
    const RayCastResult r = castRay(map, T_world_laser.x_m, T_world_laser.y_m, angle, max_range);
    expected_m_[i] = static_cast<float>(r.range_m);
    expected_state_[i] = !r.all_known ? 0 : (r.hit ? 1 : 2);
  }
  const double tan_max_incidence = std::tan(options_.max_incidence_rad);
  for (int i = 0; i < scan.beam_count; i += stride) {
    if (scan.flags[i] & (kBeamInvalid | kBeamDazzle)) continue;  // no information
    if (expected_state_[i] == 0) continue;  // expected range unknown: not compared
    RayCastResult expected;
    expected.hit = expected_state_[i] == 1;
    expected.range_m = expected_m_[i];
    // A beam at the edge of an object in the map (a neighbour's expected ray misses it, or
    // runs into unknown) grazes a corner: a small pose error flips its expected range.
    if (i >= stride && i + stride < scan.beam_count &&
        (expected_state_[i - stride] != expected_state_[i] ||
         expected_state_[i + stride] != expected_state_[i])) {
      continue;
    }
    if (expected.hit && i >= stride && i + stride < scan.beam_count) {
      // tan(incidence) = |dr/dθ| / r on a straight surface.
      const double slope =
          std::abs(double(expected_m_[i + stride]) - double(expected_m_[i - stride])) /
          (2.0 * stride * std::abs(scan.angle_increment_rad) * expected.range_m);
      if (slope > tan_max_incidence) continue;
    }
    const bool measured_return = scan.hasReturn(i);
    const double measured = measured_return ? scan.ranges_m[i] : scan.range_max_m;
    ++last_.compared;
    if (!expected.hit) {
      // Free up to max_range in the map: only a return well inside it disagrees.
      const double tol = options_.abs_tolerance_m + options_.rel_tolerance * max_range;
      if (measured_return && measured < max_range - tol) raw_[i] = 1;
      continue;
    }
    const double tol = options_.abs_tolerance_m + options_.rel_tolerance * expected.range_m;
    if (measured < expected.range_m - tol) {
      raw_[i] = 1;
    } else if (measured > expected.range_m + tol) {
      raw_[i] = 2;
    }
  }
  // Keep only runs of adjacent disagreeing beams (either kind) of at least min_run_beams.
  int i = 0;
  while (i < scan.beam_count) {
    if (raw_[i] == 0) {
      i += stride;
      continue;
    }
    int j = i;
    while (j < scan.beam_count && raw_[j] != 0) j += stride;
    if ((j - i) / stride >= options_.min_run_beams) {
      for (int k = i; k < j; k += stride) {
        verdicts_[k] = raw_[k];
        if (raw_[k] == 1)
          ++last_.shorter;
        else
          ++last_.longer;
      }
    }
    i = j;
  }
  if (last_.compared < options_.min_compared_beams) return changing_;
  average_ += options_.alpha * (last_.ratio() - average_);
  if (!changing_ && average_ >= options_.q_on)
    changing_ = true;
  else if (changing_ && average_ <= options_.q_off)
    changing_ = false;
  return changing_;
}

}  // namespace deltamap::core
