#pragma once

#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/coverage/coverage_motion.h"
#include "core/delta_mapper/delta_mapper.h"
#include "core/motion/wander_policy.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "daemon/config/daemon_config.h"
#include "daemon/health/log_ring.h"
#include "daemon/health/supervisor.h"
#include "daemon/persistence/snapshot_writer.h"
#include "daemon/rt_loop/delta_mapping_worker.h"
#include "daemon/rt_loop/exchange_endpoint.h"
#include "daemon/rt_loop/status_reporter.h"
#include "daemon/transport/lcm_transport.h"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/laser_scanner.h"
#include "hal/interfaces/mobile_base.h"
#include "hal/lcm/auction_codec.h"

namespace deltamap::daemon {

// Where the robot starts: a pose in the map, or (resuming from a snapshot) the map → odometry
// transform, so the odometry travelled since the snapshot is accounted for.
struct StartPose {
  bool from_odometry_frame = false;
  core::Pose2 T_map_robot;  // used when !from_odometry_frame
  core::Pose2 T_map_odom;   // used when from_odometry_frame
};

struct RtLoopOptions {
  int robot_id = 0;
  LoopOptions loop;
  MotionConfig motion;             // motion.enabled false: the base is never commanded
  double snapshot_period_s = 0.0;  // robot clock; 0: no periodic snapshots
  StartPose start;
  int max_inbound_per_cycle = 64;  // received messages handed to the exchange per cycle
};

// What the loop drives and feeds; everything but laser, base, clock and mapper may be null.
struct RtLoopParts {
  hal::LaserScanner* laser = nullptr;
  hal::MobileBase* base = nullptr;
  hal::Clock* clock = nullptr;
  core::DeltaMapper* mapper = nullptr;
  DeltaMappingWorker* worker = nullptr;  // null: jobs run inline on the loop (replay, tests)
  LcmTransport* transport = nullptr;     // null: nothing published or received
  ExchangeEndpoint* exchange = nullptr;
  SnapshotWriter* snapshots = nullptr;
  LoopHeartbeat* heartbeat = nullptr;
  LogRing* log = nullptr;
  const Supervisor* supervisor = nullptr;  // CPU, RSS, watchdog stops for the status
};

// Counters of the loop (loop thread; read them from there or after it stopped).
struct RtLoopCounters {
  std::uint64_t cycles = 0;
  std::uint64_t scans = 0;              // verified scans handed to the mapper
  std::uint64_t odometry = 0;           // odometry samples handed to the mapper
  std::uint64_t laser_timeouts = 0;     // laser.next() waits without a scan
  std::uint64_t laser_unavailable = 0;  // laser.next() said the device is re-initialising
  std::uint64_t laser_faults = 0;       // entries into the laser fault
  std::uint64_t base_faults = 0;        // entries into the base fault
  std::uint64_t commands = 0;           // velocity commands sent
  std::uint64_t command_errors = 0;
  std::uint64_t stops = 0;        // transitions from driving to stopped
  std::uint64_t stops_lost = 0;   // ... because tracking was lost
  std::uint64_t stale_scans = 0;  // scans too old for a command (deadline missed)
  std::uint64_t stalls = 0;       // stall events passed to the motion policy
  std::uint64_t jobs_submitted = 0;
  std::uint64_t jobs_applied = 0;
  std::uint64_t job_errors = 0;  // takeJob / applyJob refused
  std::uint64_t inbound_messages = 0;
  std::uint64_t poses_published = 0;
  std::uint64_t statuses_published = 0;
  std::uint64_t publish_refused = 0;  // the transport's queue was full or encode failed
  std::uint64_t exchange_messages_out = 0;
  std::uint64_t snapshots_captured = 0;
  std::uint64_t snapshots_busy = 0;
  std::int64_t busy_max_us = 0;  // longest processing of one scan (robot clock)
  std::int64_t busy_total_us = 0;
  // motion.policy coverage
  std::uint64_t coverage_scans = 0;     // scans whose command came from the path follower
  std::uint64_t auction_in = 0;         // auction messages handed to the agent
  std::uint64_t auction_out = 0;        // auction messages queued for the transport
  std::uint64_t auction_malformed = 0;  // auction types that failed the checked decode
};

// The verdict of the most recent local Δ-mapping job (status "last_job.*").
struct LastJob {
  int verdict = 0;  // 0 none yet, 1 accepted and merged, 2 refused
  int scans = 0;
  double acceptance = 0.0;
  core::TimestampUs finished_us = 0;  // robot clock
  std::int64_t run_us = 0;            // worker wall time
};

// The real-time loop (DESIGN.md "Time, memory, threads"): one thread, driven by scans.
// Per cycle: odometry in; wait for a scan (bounded); DeltaMapper::onScan; the wander policy's
// command to the base unless tracking is lost, a fault holds, or the scan is older than
// max_scan_age_ms (then the base is stopped); hand a ready Δ-mapping job to the worker and
// apply a finished one; received team messages to the exchange, its outbox to the transport;
// pose (10 Hz), status (1 Hz) and periodic snapshots. A scan's age is measured beyond the
// smallest recent delivery delay (laser stamps and the loop's clock may differ by a constant).
// Faults: no verified scan for laser_fault_after_ms of waiting, or a laser re-initialising (a
// pulled cable), or no odometry for base_fault_after_ms: the base is stopped and the status says
// MODE_FAULT until the device delivers again. Everything is reserved at construction; with
// motion.policy wander a cycle allocates nothing.
// motion.policy coverage: a core::CoverageMotion (time-map goals, the distributed auction,
// wavefront, path follower) drives, with the wander's command as its fall-back; it starts
// coverage_start_s after the first scan (before, the wander drives through the follower's safety
// filter). Its auction messages travel over the transport (DELTAMAP_AUCTION / BID / AWARD /
// AWARD_ACK, DELTAMAP_R<k>_GOAL: see auctionChannels()). Planning runs on the loop thread: a
// new path or bid costs a wavefront over the map (10-26 ms on 700x700 cells) and goal
// extraction allocates inside OpenCV, so with policy coverage the no-allocation guarantee does
// NOT hold for the cycles that plan (the per-scan following itself allocates nothing).
// The channels a robot with policy coverage subscribes (its team's auction traffic): the four
// auction channels and DELTAMAP_R<k>_GOAL of every teammate k (not its own).
std::vector<std::string> auctionChannels(const MotionConfig& motion, int robot_id);

class RtLoop {
 public:
  // Reserves buffers and registers the status counters; fails on a bad counter set.
  static core::Result<std::unique_ptr<RtLoop>> create(const RtLoopOptions& options,
                                                      const RtLoopParts& parts);
  ~RtLoop();
  RtLoop(const RtLoop&) = delete;
  RtLoop& operator=(const RtLoop&) = delete;

  // One cycle (blocks at most scan_wait_ms in the laser).
  void runOnce();
  // Cycles until *stop turns true.
  void run(const std::atomic<bool>* stop);
  // Shutdown: stops the base (and keeps it stopped: no more commands).
  void stopBase();
  // Applies a job the worker finished (shutdown waits for it so its merge is not lost).
  void finishPendingJob();

  // The robot_status_t mode now (MODE_*).
  std::int8_t mode() const;
  bool initialized() const { return initialized_; }
  bool laserFault() const { return laser_fault_; }
  bool baseFault() const { return base_fault_; }
  const RtLoopCounters& counters() const { return counters_; }
  const LastJob& lastJob() const { return last_job_; }
  // The odometry pose at the time of the last processed scan (whose pose estimate the mapper
  // holds): the pair a snapshot stores.
  const core::Pose2& scanOdometryPose() const { return scan_odometry_pose_; }
  bool driving() const { return driving_; }
  // policy coverage: the motion (null with policy wander).
  const core::CoverageMotion* coverage() const { return coverage_.get(); }
  const StatusReporter& status() const { return status_; }

 private:
  RtLoop(const RtLoopOptions& options, const RtLoopParts& parts);
  core::Status registerCounters();
  void drainOdometry(core::TimestampUs now_us);
  void onScan(core::TimestampUs now_us);
  void onLaserMissing(const core::Status& status, core::TimestampUs now_us);
  void commandBase();
  void ensureStopped(const char* why);
  core::Pose2 odometryAt(core::TimestampUs stamp_us) const;
  void serviceJobs(core::TimestampUs now_us);
  void recordJob(const core::LocalDeltaMappingJob& job, std::uint64_t accepted_before,
                 core::TimestampUs now_us, std::int64_t run_us);
  void serviceExchange(core::TimestampUs now_us);
  void publishPose(core::TimestampUs now_us);
  void publishStatus(core::TimestampUs now_us);
  void maybeSnapshot(core::TimestampUs now_us);
  void publishBytes(const char* channel, const std::uint8_t* data, int size);
  // policy coverage: the command for this scan (fall-back: the wander's v, w).
  void coverageCommand(double* v, double* w);
  bool onAuctionMessage(const InboundMessage& m, core::TimestampUs now_us);
  void flushAuction(core::TimestampUs now_us);

  RtLoopOptions options_;
  RtLoopParts parts_;
  core::WanderPolicy policy_;
  std::unique_ptr<core::CoverageMotion> coverage_;  // policy coverage only
  bool coverage_started_ = false;
  core::TimestampUs first_scan_us_ = -1;
  core::TimestampUs coverage_log_due_us_ = -1;  // a summary line every 30 s
  bool coverage_driving_ = false;
  core::AuctionMessage auction_in_;
  hal::AuctionWireSeq auction_seq_;
  std::uint8_t auction_buffer_[hal::kMaxAuctionMessageBytes];
  std::unique_ptr<core::LocalDeltaMappingJob> inline_job_;  // when no worker
  StatusReporter status_;
  RtLoopCounters counters_;
  LastJob last_job_;

  core::Scan scan_;
  core::Odometry odometry_;
  core::Odometry last_odometry_;
  core::Odometry previous_odometry_;
  core::Pose2 scan_odometry_pose_;
  bool initialized_ = false;
  bool have_scan_ = false;
  bool laser_fault_ = false;
  bool base_fault_ = false;
  bool driving_ = false;
  bool stopped_for_good_ = false;
  bool was_stalled_ = false;
  std::int64_t laser_waited_ms_ = 0;
  std::int64_t min_delivery_us_ = std::numeric_limits<std::int64_t>::max() / 2;
  int scans_since_min_delivery_ = 0;
  core::TimestampUs start_us_ = 0;
  core::TimestampUs last_odometry_us_ = 0;
  core::TimestampUs pose_due_us_ = -1;
  core::TimestampUs status_due_us_ = -1;
  core::TimestampUs last_snapshot_us_ = -1;
  std::int64_t pose_seq_ = 0;
  std::int64_t busy_window_max_us_ = 0;  // since the last status message

  std::string pose_channel_, status_channel_;
  std::uint8_t pose_buffer_[128];
  std::unique_ptr<std::uint8_t[]> status_buffer_;
  InboundMessage inbound_;

  // Status slots.
  int first_exchange_slot_ = 0;
  int exchange_slot_count_ = 0;
  struct Slots;
  std::unique_ptr<Slots> slots_;
};

}  // namespace deltamap::daemon
