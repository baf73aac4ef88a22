#include "daemon/persistence/snapshot_writer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "hal/files/map_png.h"
#include "hal/files/ros_map.h"

namespace deltamap::daemon {

SnapshotWriter::SnapshotWriter(SnapshotStore* store, const core::GridGeometry& geometry,
                               int robot_id)
    : store_(store),
      geometry_(geometry),
      robot_id_(robot_id),
      next_sequence_(store->nextSequence()),
      log_odds_(static_cast<std::size_t>(geometry.cellCount())),
      stamps_(static_cast<std::size_t>(geometry.cellCount())),
      encoded_(snapshotBytes(geometry.cellCount())) {
  thread_ = std::thread([this] { run(); });
}

SnapshotWriter::~SnapshotWriter() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void SnapshotWriter::copyState(const core::DeltaMapper& mapper, core::TimestampUs stamp_us,
                               const core::Pose2& T_odom_robot, bool pose_valid) {
  const std::size_t n = log_odds_.size();
  std::memcpy(log_odds_.data(), mapper.map().data().data(), n * sizeof(std::int16_t));
  std::memcpy(stamps_.data(), mapper.timeMap().stamps(), n * sizeof(double));
  accumulator_ = mapper.timeMap().accumulator();
  header_.robot_id = robot_id_;
  header_.sequence = next_sequence_++;
  header_.stamp_us = stamp_us;
  header_.geometry = geometry_;
  header_.pose_valid = pose_valid;
  header_.T_map_robot = mapper.estimate().T_map_robot;
  header_.T_odom_robot = T_odom_robot;
}

bool SnapshotWriter::capture(const core::DeltaMapper& mapper, core::TimestampUs stamp_us,
                             const core::Pose2& T_odom_robot, bool pose_valid) {
  if (!mapper.map().geometry().sameAs(geometry_)) return false;
  bool expected = false;
  if (!busy_.compare_exchange_strong(expected, true, std::memory_order_acq_rel)) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.busy;
    return false;
  }
  copyState(mapper, stamp_us, T_odom_robot, pose_valid);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = true;
    ++stats_.captured;
  }
  wake_.notify_one();
  return true;
}

core::Status SnapshotWriter::encodeAndWrite() {
  const auto t0 = std::chrono::steady_clock::now();
  encodeSnapshot(header_, log_odds_.data(), stamps_.data(), accumulator_, encoded_.data());
  const core::Status s = store_->write(header_.sequence, encoded_.data(), encoded_.size());
  const auto t1 = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(mutex_);
  stats_.last_write_us = std::chrono::duration_cast<std::chrono::microseconds>(t1 - t0).count();
  if (s.isOk()) {
    ++stats_.written;
    stats_.last_sequence = header_.sequence;
  } else {
    ++stats_.failed;
    last_error_ = s.message();
  }
  return s;
}

void SnapshotWriter::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return pending_ || stop_; });
    if (pending_) {
      lock.unlock();
      encodeAndWrite();
      lock.lock();
      pending_ = false;
      busy_.store(false, std::memory_order_release);
      idle_.notify_all();
      continue;
    }
    if (stop_) return;
  }
}

void SnapshotWriter::waitIdle() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_.wait(lock, [this] { return !pending_ && !busy_.load(std::memory_order_acquire); });
}

core::Status SnapshotWriter::writeNow(const core::DeltaMapper& mapper, core::TimestampUs stamp_us,
                                      const core::Pose2& T_odom_robot, bool pose_valid) {
  if (!mapper.map().geometry().sameAs(geometry_)) {
    return core::invalidArgument("snapshot: the map's geometry changed");
  }
  waitIdle();
  bool expected = false;
  while (!busy_.compare_exchange_strong(expected, true, std::memory_order_acq_rel)) {
    expected = false;
    waitIdle();
  }
  copyState(mapper, stamp_us, T_odom_robot, pose_valid);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.captured;
  }
  const core::Status s = encodeAndWrite();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    busy_.store(false, std::memory_order_release);
  }
  idle_.notify_all();
  return s;
}

SnapshotWriterStats SnapshotWriter::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

std::string SnapshotWriter::lastError() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_error_;
}

core::Status exportMaps(const core::OccupancyGrid& map, const core::TimeMap& time_map,
                        const std::string& dir, int robot_id) {
  if (auto s = makeFolders(dir); !s.isOk()) return s;
  const std::string base = dir + "/r" + std::to_string(robot_id);
  core::ProbabilityGrid p;
  map.toProbability(&p);
  if (auto s = hal::saveRosMap(base + "_map.yaml", p); !s.isOk()) return s;
  if (auto s = hal::saveMapPng(base + "_map.png", p); !s.isOk()) return s;
  core::ProbabilityGrid t;
  t.geometry = time_map.geometry();
  t.cells.resize(static_cast<std::size_t>(t.geometry.cellCount()));
  for (std::int64_t i = 0; i < t.geometry.cellCount(); ++i) {
    t.cells[static_cast<std::size_t>(i)] =
        static_cast<std::int8_t>(std::lround(100.0 * std::clamp(time_map.value(i), 0.0, 1.0)));
  }
  if (auto s = hal::saveRosMap(base + "_timemap.yaml", t, hal::RosMapMode::kScale); !s.isOk()) {
    return s;
  }
  return hal::saveTimeMapPng(base + "_timemap.png", time_map);
}

}  // namespace deltamap::daemon
