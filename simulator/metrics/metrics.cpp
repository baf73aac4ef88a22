#include "simulator/metrics/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace deltamap::sim {

double localizationError(const core::Pose2& gt, const core::Pose2& est) {
  return std::hypot(gt.x_m - est.x_m, gt.y_m - est.y_m);
}

void AveragedSeries::add(int k, double t_s, double value) {
  if (k < 0) return;
  if (k >= size()) samples_.resize(k + 1);
  Sample& s = samples_[k];
  if (s.count == 0) s.t_s = t_s;
  s.sum += value;
  ++s.count;
}

double AveragedSeries::mean(int k) const {
  const Sample& s = samples_[k];
  return s.count == 0 ? 0.0 : s.sum / s.count;
}

std::string AveragedSeries::toCsv(const std::string& value_name) const {
  std::string out = "t_s," + value_name + ",contributors\n";
  char line[96];
  for (int k = 0; k < size(); ++k) {
    if (samples_[k].count == 0) continue;
    std::snprintf(line, sizeof(line), "%.3f,%.6f,%d\n", samples_[k].t_s, mean(k),
                  samples_[k].count);
    out += line;
  }
  return out;
}

core::Result<core::AcceptanceResult> mapAcceptance(const core::OccupancyGrid& map,
                                                   const core::TriStateGrid& truth,
                                                   core::TriStateGrid* scratch) {
  map.toTriState(scratch);
  return core::acceptanceIndex(*scratch, truth);
}

bool segmentHitsRect(double x0, double y0, double x1, double y1, const RectM& r, double margin_m) {
  const double xmin = r.x_m - margin_m, xmax = r.x_m + r.w_m + margin_m;
  const double ymin = r.y_m - margin_m, ymax = r.y_m + r.h_m + margin_m;
  double t0 = 0.0, t1 = 1.0;
  const double d[2] = {x1 - x0, y1 - y0};
  const double p[2] = {x0, y0};
  const double lo[2] = {xmin, ymin}, hi[2] = {xmax, ymax};
  for (int a = 0; a < 2; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (p[a] < lo[a] || p[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - p[a]) / d[a], tb = (hi[a] - p[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

void ChangeObserver::addChange(int change_index, const MapChange& change) {
  if (change_index >= static_cast<int>(seen_at_.size())) seen_at_.resize(change_index + 1, -1);
  pending_.erase(std::remove_if(pending_.begin(), pending_.end(),
                                [&](const Pending& p) { return p.slot == change.slot; }),
                 pending_.end());
  pending_.push_back({change_index, change.slot, change.area});
}

void ChangeObserver::onScan(const core::Pose2& T_world_laser, const core::Scan& scan,
                            core::TimestampUs now_us) {
  if (pending_.empty()) return;
  const double lx = T_world_laser.x_m, ly = T_world_laser.y_m;
  for (std::size_t k = 0; k < pending_.size();) {
    const Pending& p = pending_[k];
    // Cheap rejection: the slot is out of laser range.
    const double px = std::clamp(lx, p.area.x_m, p.area.x_m + p.area.w_m);
    const double py = std::clamp(ly, p.area.y_m, p.area.y_m + p.area.h_m);
    bool seen = false;
    if (std::hypot(px - lx, py - ly) <= scan.range_max_m) {
      for (int i = 0; i < scan.beam_count && !seen; ++i) {
        if (scan.flags[i] & (core::kBeamInvalid | core::kBeamDazzle)) continue;
        const double r = scan.hasReturn(i) ? scan.ranges_m[i] : scan.range_max_m;
        const double a = T_world_laser.theta_rad + scan.angle(i);
        seen =
            segmentHitsRect(lx, ly, lx + r * std::cos(a), ly + r * std::sin(a), p.area, margin_m_);
      }
    }
    if (seen) {
      seen_at_[p.index] = now_us;
      pending_.erase(pending_.begin() + static_cast<long>(k));
    } else {
      ++k;
    }
  }
}

int ChangeObserver::seenCount() const {
  int n = 0;
  for (core::TimestampUs t : seen_at_) n += t >= 0;
  return n;
}

}  // namespace deltamap::sim
