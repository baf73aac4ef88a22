#include "simulator/world/forklift.h"

#include <algorithm>
#include <cmath>

namespace deltamap::sim {

core::Status ForkliftOptions::validate() const {
  if (!std::isfinite(period_s) || period_s <= 0.0) {
    return core::invalidArgument("forklift.period_s: must be positive");
  }
  if (!std::isfinite(start_s) || start_s < 0.0) {
    return core::invalidArgument("forklift.start_s: must be >= 0");
  }
  if (!std::isfinite(clearance_m) || clearance_m < 0.0) {
    return core::invalidArgument("forklift.clearance_m: must be >= 0");
  }
  if (!std::isfinite(add_probability) || add_probability > 1.0) {
    return core::invalidArgument("forklift.add_probability: must be <= 1 (negative: balanced)");
  }
  return core::Status::ok();
}

Forklift::Forklift(const ForkliftOptions& options, std::uint64_t seed)
    : options_(options), rng_(seed ^ 0xf0f1c1f7ULL), next_us_(core::secondsToUs(options.start_s)) {}

bool Forklift::clearOfRobots(const RectM& a, const std::vector<RobotDisk>& robots) const {
  const double keep = options_.clearance_m + options_.robot_radius_m;
  for (const RobotDisk& r : robots) {
    const double px = std::clamp(r.x_m, a.x_m, a.x_m + a.w_m);
    const double py = std::clamp(r.y_m, a.y_m, a.y_m + a.h_m);
    if (std::hypot(px - r.x_m, py - r.y_m) < keep) return false;
  }
  return true;
}

bool Forklift::step(core::TimestampUs now_us, const std::vector<RobotDisk>& robots, World* world,
                    MapChange* change) {
  if (now_us < next_us_) return false;
  while (next_us_ <= now_us) next_us_ += core::secondsToUs(options_.period_s);

  int accessible = 0, accessible_filled = 0;
  for (int i = 0; i < world->slotCount(); ++i) {
    if (!world->slot(i).forklift_access) continue;
    ++accessible;
    accessible_filled += world->slotFilled(i) ? 1 : 0;
  }
  if (accessible == 0) {
    ++skipped_;
    return false;
  }
  const double p_add =
      options_.add_probability >= 0.0
          ? options_.add_probability
          : 1.0 - static_cast<double>(accessible_filled) / static_cast<double>(accessible);
  const double u = static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
  bool add = u < p_add;
  for (int attempt = 0; attempt < 2; ++attempt, add = !add) {
    candidates_.clear();
    for (int i = 0; i < world->slotCount(); ++i) {
      const SlotSpec& s = world->slot(i);
      if (!s.forklift_access || world->slotFilled(i) == add) continue;
      if (!clearOfRobots(s.area, robots)) continue;
      candidates_.push_back(i);
    }
    if (candidates_.empty()) continue;
    const int slot = candidates_[rng_() % candidates_.size()];
    world->setSlotFilled(slot, add);
    MapChange c;
    c.stamp_us = now_us;
    c.slot = slot;
    c.added = add;
    c.area = world->slot(slot).area;
    c.filled_after = world->filledCount();
    log_.push_back(c);
    if (change != nullptr) *change = c;
    return true;
  }
  ++skipped_;
  return false;
}

}  // namespace deltamap::sim
