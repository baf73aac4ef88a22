#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "core/types/pose2.h"
#include "core/types/status.h"
#include "daemon/persistence/snapshot_store.h"

namespace deltamap::daemon {

// Counters of the snapshot writer (health).
struct SnapshotWriterStats {
  std::uint64_t captured = 0;  // states copied off the loop
  std::uint64_t written = 0;   // snapshots durably in place
  std::uint64_t failed = 0;    // writes that failed (disk full, folder gone)
  std::uint64_t busy = 0;      // captures refused: the previous write was still running
  std::int64_t last_sequence = -1;
  std::int64_t last_write_us = 0;  // wall time the last write took (encode + write + fsync)
};

// Writes snapshots of a DeltaMapper's map and time-map off the real-time loop. capture() runs
// on the loop thread: it copies the cells and time-map stamps into buffers reserved at
// construction (memcpy, no allocation) and wakes the writer thread, which encodes and writes
// the file through the SnapshotStore. While a write is in progress, capture() refuses (and
// counts) instead of waiting: a slow disk never delays a scan.
class SnapshotWriter {
 public:
  // Reserves buffers for maps of `geometry` and starts the writer thread.
  SnapshotWriter(SnapshotStore* store, const core::GridGeometry& geometry, int robot_id);
  ~SnapshotWriter();
  SnapshotWriter(const SnapshotWriter&) = delete;
  SnapshotWriter& operator=(const SnapshotWriter&) = delete;

  // Loop thread: copies the state (pose_valid: the tracker is tracking; T_odom_robot: the
  // latest odometry pose given to the mapper). False when the writer is still busy.
  bool capture(const core::DeltaMapper& mapper, core::TimestampUs stamp_us,
               const core::Pose2& T_odom_robot, bool pose_valid);
  // Waits until no write is pending or running.
  void waitIdle();
  // Shutdown path: waits for a pending write, then captures and writes on the caller's thread.
  core::Status writeNow(const core::DeltaMapper& mapper, core::TimestampUs stamp_us,
                        const core::Pose2& T_odom_robot, bool pose_valid);
  SnapshotWriterStats stats() const;
  // The last write error ("" when none).
  std::string lastError() const;

 private:
  void copyState(const core::DeltaMapper& mapper, core::TimestampUs stamp_us,
                 const core::Pose2& T_odom_robot, bool pose_valid);
  core::Status encodeAndWrite();
  void run();

  SnapshotStore* store_;
  const core::GridGeometry geometry_;
  const int robot_id_;
  std::int64_t next_sequence_;

  // Capture buffers: written by the loop while idle_, read by the writer while busy.
  SnapshotHeader header_;
  std::vector<std::int16_t> log_odds_;
  std::vector<double> stamps_;
  double accumulator_ = 0.0;
  std::vector<std::uint8_t> encoded_;

  std::atomic<bool> busy_{false};
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  bool pending_ = false;       // guarded by mutex_
  bool stop_ = false;          // guarded by mutex_
  SnapshotWriterStats stats_;  // guarded by mutex_
  std::string last_error_;     // guarded by mutex_
  std::thread thread_;
};

// Writes the map (ROS map_server YAML + PGM, and PNG) and the time-map (YAML + PGM in scale
// mode, value 1 → 100, and a PNG like the paper's Fig. 3) as <dir>/r<id>_map.{yaml,pgm,png} and
// <dir>/r<id>_timemap.{yaml,pgm,png}, each file written atomically (temp, fsync, rename).
core::Status exportMaps(const core::OccupancyGrid& map, const core::TimeMap& time_map,
                        const std::string& dir, int robot_id);

}  // namespace deltamap::daemon
