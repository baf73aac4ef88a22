#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// One stored scan: the paper's p (row of P, eq. 1) and l (row of L, eq. 2), plus the odometry
// pose at the same instant (the scan graph's odometry edges come from it).
struct StoredScan {
  Pose2 T_map_robot;   // pose estimate in the map frame when the scan was taken
  Pose2 T_odom_robot;  // wheel odometry at the same time
  Scan scan;
  // Per beam, the change detector's verdict (0 agrees, 1 shorter, 2 longer than the map).
  std::array<std::uint8_t, kMaxBeams> verdicts{};
};

struct ScanStoreOptions {
  int capacity = 200;               // entries reserved at start-up
  double min_travel_m = 0.10;       // store only after this much motion since the last entry...
  double min_rotation_rad = 0.087;  // ...or this much rotation (5°)
  Status validate() const;
};

// Fixed-capacity store of (pose, scan) pairs for local Δ-mapping (paper Algorithm 1, lines 7-8).
//
// Full policy (documented, never a crash): when a scan arrives and the store is full, every
// second entry is dropped (entries 1, 3, 5, ... of the oldest-first order; the first and the
// newest are kept), halving the density over the whole change episode, and the motion gate is
// doubled so the store fills at the new density from then on. Coverage of the whole episode is
// kept rather than only its end. thinnings() counts how often this happened.
class ScanStore {
 public:
  explicit ScanStore(const ScanStoreOptions& options);

  // Offers a scan; returns true when it was stored (false: gated out by the motion gate).
  // Never allocates.
  // verdicts (may be null): the change detector's per-beam verdicts for this scan.
  bool offer(const Pose2& T_map_robot, const Pose2& T_odom_robot, const Scan& scan,
             const std::array<std::uint8_t, kMaxBeams>* verdicts = nullptr);
  void clear();

  int size() const { return size_; }
  bool empty() const { return size_ == 0; }
  int capacity() const { return options_.capacity; }
  // Entry i in oldest-first order, 0 <= i < size().
  const StoredScan& at(int i) const { return entries_[static_cast<std::size_t>(i)]; }
  std::uint64_t thinnings() const { return thinnings_; }

 private:
  void thin();

  ScanStoreOptions options_;
  std::vector<StoredScan> entries_;
  int size_ = 0;
  double gate_scale_ = 1.0;
  std::uint64_t thinnings_ = 0;
};

}  // namespace deltamap::core
