#include "core/scan/scan_store.h"

#include <cmath>

namespace deltamap::core {

Status ScanStoreOptions::validate() const {
  if (capacity < 4 || capacity > 100000) {
    return invalidArgument("scan_store.capacity must be in [4, 100000]");
  }
  if (!std::isfinite(min_travel_m) || min_travel_m < 0.0) {
    return invalidArgument("scan_store.min_travel_m must be a finite number >= 0");
  }
  if (!std::isfinite(min_rotation_rad) || min_rotation_rad < 0.0) {
    return invalidArgument("scan_store.min_rotation_rad must be a finite number >= 0");
  }
  return Status::ok();
}

ScanStore::ScanStore(const ScanStoreOptions& options)
    : options_(options), entries_(static_cast<std::size_t>(options.capacity)) {}

bool ScanStore::offer(const Pose2& T_map_robot, const Pose2& T_odom_robot, const Scan& scan,
                      const std::array<std::uint8_t, kMaxBeams>* verdicts) {
  if (!T_map_robot.isFinite() || !T_odom_robot.isFinite()) return false;
  if (size_ > 0) {
    const Pose2 delta = at(size_ - 1).T_odom_robot.between(T_odom_robot);
    const double travel = std::hypot(delta.x_m, delta.y_m);
    const double rotation = std::abs(delta.theta_rad);
    if (travel < options_.min_travel_m * gate_scale_ &&
        rotation < options_.min_rotation_rad * gate_scale_) {
      return false;
    }
  }
  if (size_ == options_.capacity) thin();
  StoredScan& e = entries_[static_cast<std::size_t>(size_)];
  e.T_map_robot = T_map_robot;
  e.T_odom_robot = T_odom_robot;
  e.scan = scan;
  if (verdicts != nullptr) {
    e.verdicts = *verdicts;
  } else {
    e.verdicts.fill(0);
  }
  ++size_;
  return true;
}

void ScanStore::thin() {
  // Keep entries 0, 2, 4, ... and always the newest one.
  int w = 0;
  for (int r = 0; r < size_; r += 2) entries_[static_cast<std::size_t>(w++)] = entries_[r];
  if ((size_ - 1) % 2 != 0) entries_[static_cast<std::size_t>(w++)] = entries_[size_ - 1];
  size_ = w;
  gate_scale_ *= 2.0;
  ++thinnings_;
}

void ScanStore::clear() {
  size_ = 0;
  gate_scale_ = 1.0;
}

}  // namespace deltamap::core
