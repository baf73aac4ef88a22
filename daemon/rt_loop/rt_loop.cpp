#include "daemon/rt_loop/rt_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "hal/lcm/channels.h"

namespace deltamap::daemon {
namespace {

using Mode = deltamap::robot_status_t;
constexpr std::size_t kStatusBufferBytes = kMaxOutboundBytes;
constexpr int kMaxExchangeCounters = 128;

std::int64_t msToUs(int ms) { return static_cast<std::int64_t>(ms) * 1000; }

// A periodic event at `period_s` on average: true when now reaches *due_us (-1: at once),
// which then moves one period on (from the previous due time, so the rate does not drift to
// the scan rate's multiples; from now when the loop fell a whole period behind).
bool due(core::TimestampUs now_us, double period_s, core::TimestampUs* due_us) {
  if (*due_us >= 0 && now_us < *due_us) return false;
  const auto period_us = static_cast<core::TimestampUs>(period_s * 1e6);
  *due_us = (*due_us < 0 ? now_us : *due_us) + period_us;
  if (*due_us <= now_us) *due_us = now_us + period_us;
  return true;
}

}  // namespace

std::vector<std::string> auctionChannels(const MotionConfig& motion, int robot_id) {
  std::vector<std::string> channels;
  if (motion.policy != MotionPolicy::kCoverage || !motion.enabled) return channels;
  channels = {hal::kChannelAuction, hal::kChannelBid, hal::kChannelAward, hal::kChannelAwardAck};
  for (int k : motion.coverage.auction.team_ids) {
    if (k != robot_id) channels.push_back(hal::robotChannel(k, hal::kRobotGoal));
  }
  return channels;
}

struct RtLoop::Slots {
  int scans, scans_rejected, scans_without_odometry, lost_scans, stored_scans;
  int jobs_started, merges_accepted, merges_refused, peer_tiles_merged;
  int laser_timeouts, laser_unavailable, laser_faults, laser_crc_errors, laser_framing_errors,
      laser_reinitialisations;
  int base_faults, base_checksum_errors, base_reconnects;
  int commands, stops_lost, stale_scans, watchdog_stops;
  int inbound_dropped, inbound_oversized, outbound_dropped, publish_refused, publish_errors;
  int snapshots_written, snapshots_failed, snapshots_busy;
  int loop_busy_us, cpu_permille, rss_kb, store_capacity, match_quality, busy_max_us;
  int job_verdict, job_scans, job_acceptance, job_age_ms, job_run_ms;
  // policy coverage only (-1 otherwise: not in the status message).
  int cov_started = -1, cov_reached = -1, cov_abandoned = -1, cov_held = -1, auc_in = -1,
      auc_won = -1;
  // Exchange counter k (in forEachCounter order) goes to slot exchange[k], -1 when it did
  // not fit the message.
  int exchange[kMaxExchangeCounters];
  int exchange_count = 0;
};

core::Result<std::unique_ptr<RtLoop>> RtLoop::create(const RtLoopOptions& options,
                                                     const RtLoopParts& parts) {
  if (parts.laser == nullptr || parts.base == nullptr || parts.clock == nullptr ||
      parts.mapper == nullptr) {
    return core::invalidArgument("rt loop: laser, base, clock and mapper are required");
  }
  RtLoopOptions checked = options;
  checked.motion.coverage.auction.self_id = options.robot_id;
  if (auto s = checked.loop.validate(); !s.isOk()) return s;
  if (auto s = checked.motion.validate(); !s.isOk()) return s;
  std::unique_ptr<RtLoop> loop(new RtLoop(checked, parts));
  if (checked.motion.policy == MotionPolicy::kCoverage && checked.motion.enabled) {
    auto motion =
        core::CoverageMotion::create(checked.motion.coverage, parts.mapper->map().geometry());
    if (!motion.isOk()) {
      return core::invalidArgument("motion.coverage: " + motion.status().message());
    }
    loop->coverage_ = std::move(*motion);
  }
  if (auto s = loop->registerCounters(); !s.isOk()) return s;
  return loop;
}

RtLoop::RtLoop(const RtLoopOptions& options, const RtLoopParts& parts)
    : options_(options),
      parts_(parts),
      policy_(options.motion.wander, static_cast<std::uint64_t>(options.motion.seed)),
      status_(options.robot_id),
      pose_channel_(hal::robotChannel(options.robot_id, hal::kRobotPose)),
      status_channel_(hal::robotChannel(options.robot_id, hal::kRobotStatus)),
      status_buffer_(new std::uint8_t[kStatusBufferBytes]),
      slots_(std::make_unique<Slots>()) {
  if (parts_.worker == nullptr) inline_job_ = parts_.mapper->createJob();
  start_us_ = parts_.clock->now();
  last_odometry_us_ = start_us_;
}

RtLoop::~RtLoop() = default;

core::Status RtLoop::registerCounters() {
  Slots& s = *slots_;
  struct Entry {
    int* slot;
    const char* name;
  } entries[] = {
      {&s.scans, "scans"},
      {&s.scans_rejected, "scans_rejected"},
      {&s.scans_without_odometry, "scans_without_odometry"},
      {&s.lost_scans, "lost_scans"},
      {&s.stored_scans, "stored_scans"},
      {&s.jobs_started, "delta.jobs_started"},
      {&s.merges_accepted, "delta.merges_accepted"},
      {&s.merges_refused, "delta.merges_refused"},
      {&s.peer_tiles_merged, "peer_tiles_merged"},
      {&s.laser_timeouts, "laser.timeouts"},
      {&s.laser_unavailable, "laser.unavailable"},
      {&s.laser_faults, "laser.faults"},
      {&s.laser_crc_errors, "laser.crc_errors"},
      {&s.laser_framing_errors, "laser.framing_errors"},
      {&s.laser_reinitialisations, "laser.reinitialisations"},
      {&s.base_faults, "base.faults"},
      {&s.base_checksum_errors, "base.checksum_errors"},
      {&s.base_reconnects, "base.reconnects"},
      {&s.commands, "motion.commands"},
      {&s.stops_lost, "motion.stops_lost"},
      {&s.stale_scans, "motion.stale_scans"},
      {&s.watchdog_stops, "motion.watchdog_stops"},
      {&s.inbound_dropped, "queue.inbound_dropped"},
      {&s.inbound_oversized, "queue.inbound_oversized"},
      {&s.outbound_dropped, "queue.outbound_dropped"},
      {&s.publish_refused, "queue.publish_refused"},
      {&s.publish_errors, "queue.publish_errors"},
      {&s.snapshots_written, "snapshots.written"},
      {&s.snapshots_failed, "snapshots.failed"},
      {&s.snapshots_busy, "snapshots.busy"},
      {&s.loop_busy_us, "loop.busy_us"},
      {&s.cpu_permille, "gauge.cpu_permille"},
      {&s.rss_kb, "gauge.rss_kb"},
      {&s.store_capacity, "gauge.store_capacity"},
      {&s.match_quality, "gauge.match_quality_permille"},
      {&s.busy_max_us, "gauge.loop_busy_max_us"},
      {&s.job_verdict, "last_job.verdict"},
      {&s.job_scans, "last_job.scans"},
      {&s.job_acceptance, "last_job.acceptance_permille"},
      {&s.job_age_ms, "last_job.age_ms"},
      {&s.job_run_ms, "last_job.run_ms"},
  };
  for (const Entry& e : entries) {
    auto slot = status_.add(e.name);
    if (!slot.isOk()) return slot.status();
    *e.slot = *slot;
  }
  if (coverage_ != nullptr) {
    // robot_status_t holds 64 counters and the loop's 41 plus the exchange's 23 fill it: these
    // six push the exchange's last six (dispatch_bytes ... tiles_received) out of the status
    // (logged at start-up). The rest of the figures: RtLoop::coverage()->stats(), counters().
    const Entry coverage_entries[] = {
        {&s.cov_started, "coverage.goals_started"},
        {&s.cov_reached, "coverage.goals_done"},
        {&s.cov_abandoned, "coverage.goals_abandoned"},
        {&s.cov_held, "coverage.goals_held"},
        {&s.auc_in, "auction.messages_in"},
        {&s.auc_won, "auction.goals_won"},
    };
    for (const Entry& e : coverage_entries) {
      auto slot = status_.add(e.name);
      if (!slot.isOk()) return slot.status();
      *e.slot = *slot;
    }
  }
  if (parts_.exchange != nullptr) {
    struct Context {
      RtLoop* loop;
      std::vector<std::string> skipped;
      core::Status error;
    } context{this, {}, core::Status::ok()};
    parts_.exchange->forEachCounter(
        [](void* c, const char* name, std::uint64_t) {
          auto* ctx = static_cast<Context*>(c);
          Slots& slots = *ctx->loop->slots_;
          if (slots.exchange_count >= kMaxExchangeCounters) {
            ctx->skipped.emplace_back(name);
            return;
          }
          int slot = -1;
          if (ctx->loop->status_.count() < deltamap::robot_status_t::MAX_COUNTERS) {
            auto r = ctx->loop->status_.add(std::string("x.") + name);
            if (r.isOk()) {
              slot = *r;
            } else if (ctx->error.isOk()) {
              ctx->error = r.status();
            }
          } else {
            ctx->skipped.emplace_back(name);
          }
          slots.exchange[slots.exchange_count++] = slot;
        },
        &context);
    if (!context.error.isOk()) return context.error;
    if (!context.skipped.empty() && parts_.log != nullptr) {
      std::string names;
      for (const std::string& n : context.skipped) names += " " + n;
      parts_.log->post("status: %zu exchange counters do not fit robot_status_t:%s",
                       context.skipped.size(), names.c_str());
    }
  }
  return core::Status::ok();
}

std::int8_t RtLoop::mode() const {
  if (laser_fault_ || base_fault_) return Mode::MODE_FAULT;
  if (!initialized_ || !have_scan_) return Mode::MODE_STARTING;
  const core::TrackingState t = parts_.mapper->estimate().state;
  if (t != core::TrackingState::kTracking) return Mode::MODE_LOST;
  switch (parts_.mapper->phase()) {
    case core::DeltaMapperPhase::kTracking:
      return Mode::MODE_MONITORING;
    case core::DeltaMapperPhase::kCollecting:
      return Mode::MODE_STORING;
    case core::DeltaMapperPhase::kJobReady:
    case core::DeltaMapperPhase::kJobRunning:
      return Mode::MODE_UPDATING;
  }
  return Mode::MODE_MONITORING;
}

void RtLoop::drainOdometry(core::TimestampUs now_us) {
  for (int i = 0; i < 64; ++i) {
    if (!parts_.base->next(&odometry_, 0).isOk()) break;
    ++counters_.odometry;
    previous_odometry_ = last_odometry_;
    last_odometry_ = odometry_;
    last_odometry_us_ = now_us;
    if (!initialized_) {
      const core::Pose2 T_map_robot = options_.start.from_odometry_frame
                                          ? options_.start.T_map_odom.compose(odometry_.pose)
                                          : options_.start.T_map_robot;
      parts_.mapper->initialize(T_map_robot, odometry_);
      initialized_ = true;
      if (parts_.log) {
        parts_.log->post("initialised at (%.3f, %.3f, %.3f) in the map", T_map_robot.x_m,
                         T_map_robot.y_m, T_map_robot.theta_rad);
      }
      continue;
    }
    parts_.mapper->onOdometry(odometry_);
  }
  const bool silent = now_us - last_odometry_us_ > msToUs(options_.loop.base_fault_after_ms);
  if (silent && !base_fault_) {
    base_fault_ = true;
    ++counters_.base_faults;
    ensureStopped("base fault");
    if (parts_.log) {
      parts_.log->post("FAULT: no odometry for %.1f s: base stopped",
                       core::usToSeconds(now_us - last_odometry_us_));
    }
  } else if (!silent && base_fault_) {
    base_fault_ = false;
    if (parts_.log) parts_.log->post("base back: odometry flows again");
  }
}

core::Pose2 RtLoop::odometryAt(core::TimestampUs stamp_us) const {
  // As DeltaMapper does: linear inter-/extrapolation on the motion between the last two
  // samples, so the pose estimate of a scan and this odometry pose belong together.
  const core::TimestampUs span = last_odometry_.stamp_us - previous_odometry_.stamp_us;
  if (span <= 0) return last_odometry_.pose;
  const double f =
      static_cast<double>(stamp_us - previous_odometry_.stamp_us) / static_cast<double>(span);
  const core::Pose2 delta = previous_odometry_.pose.between(last_odometry_.pose);
  return previous_odometry_.pose.compose({delta.x_m * f, delta.y_m * f, delta.theta_rad * f});
}

void RtLoop::ensureStopped(const char* why) {
  parts_.base->stop();
  if (driving_) {
    driving_ = false;
    ++counters_.stops;
    if (parts_.log) parts_.log->post("base stopped: %s", why);
  }
}

void RtLoop::onLaserMissing(const core::Status& status, core::TimestampUs /*now_us*/) {
  if (status.code() == core::StatusCode::kUnavailable) {
    ++counters_.laser_unavailable;
  } else {
    ++counters_.laser_timeouts;
  }
  laser_waited_ms_ += options_.loop.scan_wait_ms;
  const bool fault = status.code() == core::StatusCode::kUnavailable ||
                     laser_waited_ms_ >= options_.loop.laser_fault_after_ms;
  if (fault && !laser_fault_) {
    laser_fault_ = true;
    ++counters_.laser_faults;
    ensureStopped("laser fault");
    if (parts_.log) {
      parts_.log->post("FAULT: laser %s: base stopped",
                       status.code() == core::StatusCode::kUnavailable
                           ? "unavailable (re-initialising: cable, power?)"
                           : "silent");
    }
  }
  if (laser_fault_) parts_.base->stop();  // keep the base's watchdog fed with zeros
}

void RtLoop::coverageCommand(double* v, double* w) {
  const core::TimestampUs now_us = parts_.clock->now();
  if (first_scan_us_ < 0) first_scan_us_ = now_us;
  if (!coverage_started_ &&
      core::usToSeconds(now_us - first_scan_us_) >= options_.motion.coverage_start_s) {
    coverage_->start(now_us);
    coverage_started_ = true;
    if (parts_.log) parts_.log->post("coverage started (auction, wavefront, path follower)");
  }
  const core::DeltaMapper& m = *parts_.mapper;
  const bool trusted = m.estimate().state == core::TrackingState::kTracking;
  const core::Pose2& T_robot_laser = m.options().tracker.T_robot_laser;
  coverage_driving_ = false;
  if (!coverage_started_) {
    coverage_->filter(m.map(), *v, *w, m.estimate().T_map_robot, scan_, T_robot_laser, now_us, v,
                      w);
    return;
  }
  const core::MotionMode mode =
      coverage_->onScan(m.map(), m.timeMap(), m.estimate().T_map_robot, trusted, scan_,
                        T_robot_laser, now_us, *v, *w, v, w);
  coverage_driving_ = mode == core::MotionMode::kCoverage;
  if (coverage_driving_) ++counters_.coverage_scans;
}

bool RtLoop::onAuctionMessage(const InboundMessage& m, core::TimestampUs now_us) {
  const hal::AuctionDecodeResult r =
      hal::decodeAuctionMessage(m.data, m.size, -1, options_.robot_id, &auction_in_);
  switch (r) {
    case hal::AuctionDecodeResult::kNotAuction:
      return false;
    case hal::AuctionDecodeResult::kMalformed:
      ++counters_.auction_malformed;
      return true;
    case hal::AuctionDecodeResult::kIgnored:
      return true;  // our own echo, an operator's goal
    case hal::AuctionDecodeResult::kOk:
      break;
  }
  ++counters_.auction_in;
  hal::deliverAuctionMessage(auction_in_, now_us, &coverage_->auction());
  return true;
}

void RtLoop::flushAuction(core::TimestampUs now_us) {
  core::AuctionAgent& a = coverage_->auction();
  char channel[kChannelNameBytes];
  for (int i = 0; i < a.outboxSize(); ++i) {
    const core::AuctionMessage& m = a.outboxMessage(i);
    const int n = hal::encodeAuctionMessage(m, options_.robot_id, now_us, &auction_seq_,
                                            auction_buffer_, sizeof(auction_buffer_));
    if (n <= 0) {
      ++counters_.publish_refused;
      continue;
    }
    publishBytes(hal::auctionChannel(m, channel, sizeof(channel)), auction_buffer_, n);
    ++counters_.auction_out;
  }
  a.clearOutbox();
}

void RtLoop::commandBase() {
  if (!options_.motion.enabled || stopped_for_good_) return;
  // Coverage keeps its auction and leases going while the base is held (lost goals are given
  // back after lost_release_s); its command is dropped then.
  auto holdCoverage = [this] {
    if (coverage_ == nullptr) return;
    double v = 0.0, w = 0.0;
    coverageCommand(&v, &w);
    coverage_driving_ = false;
  };
  if (laser_fault_ || base_fault_) {
    holdCoverage();
    ensureStopped("fault");
    return;
  }
  if (parts_.mapper->estimate().state != core::TrackingState::kTracking) {
    holdCoverage();
    if (driving_) ++counters_.stops_lost;
    ensureStopped("tracking lost");
    return;
  }
  // The scan's age beyond the usual delivery delay: laser stamps and the loop's clock may
  // differ by a constant (the world server stamps scans on the robot's clock with its
  // scenario offset; LcmClock runs on the team's simulated time), so the smallest recent
  // delivery delay is the reference.
  const std::int64_t age_us = parts_.clock->now() - scan_.stamp_us - min_delivery_us_;
  if (age_us > msToUs(options_.loop.max_scan_age_ms)) {
    holdCoverage();
    ++counters_.stale_scans;
    ensureStopped("scan older than max_scan_age_ms (loop late)");
    return;
  }
  const hal::BaseStatus base = parts_.base->status();
  const bool stalled = base.left_stall || base.right_stall;
  // Every cycle of a stall re-arms the escape (as deltamap-sim does): a stall that outlasts one
  // escape (wedged against something the laser cannot see) keeps the base escaping instead of
  // wandering back into it. Counted once per stall.
  if (stalled) policy_.onStall();
  if (stalled && !was_stalled_) {
    ++counters_.stalls;
    // The follower's plan did not foresee it: blocked (replan or give the goal up).
    if (coverage_ != nullptr && coverage_driving_) coverage_->onStall(parts_.clock->now());
  }
  was_stalled_ = stalled;
  double v = 0.0, w = 0.0;
  policy_.command(&v, &w);
  if (coverage_ != nullptr) coverageCommand(&v, &w);  // the wander is the fall-back
  if (parts_.base->command(v, w).isOk()) {
    ++counters_.commands;
    driving_ = true;
  } else {
    ++counters_.command_errors;
  }
}

void RtLoop::onScan(core::TimestampUs now_us) {
  laser_waited_ms_ = 0;
  if (laser_fault_) {
    laser_fault_ = false;
    if (parts_.log) parts_.log->post("laser back: scans flow again");
  }
  drainOdometry(now_us);
  if (!initialized_) return;  // no odometry yet: no pose to track from
  ++counters_.scans;
  have_scan_ = true;
  parts_.mapper->onScan(scan_);
  scan_odometry_pose_ = odometryAt(scan_.stamp_us);
  policy_.onScan(scan_);
  const std::int64_t delivery_us = now_us - scan_.stamp_us;
  if (delivery_us < min_delivery_us_ || ++scans_since_min_delivery_ > 3000) {
    min_delivery_us_ = delivery_us;  // re-learnt every 3000 scans (a clock may step)
    scans_since_min_delivery_ = 0;
  }
  commandBase();
}

void RtLoop::recordJob(const core::LocalDeltaMappingJob& job, std::uint64_t accepted_before,
                       core::TimestampUs now_us, std::int64_t run_us) {
  const bool merged = parts_.mapper->counters().merges_accepted > accepted_before;
  last_job_.verdict = merged ? 1 : 2;
  last_job_.scans = job.scanCount();
  last_job_.acceptance = job.alignment().acceptance;
  last_job_.finished_us = now_us;
  last_job_.run_us = run_us;
  if (parts_.log) {
    parts_.log->post("local delta-mapping: %s, %d scans, acceptance %.3f, %.0f ms (%s)",
                     merged ? "merged" : "refused", job.scanCount(), job.alignment().acceptance,
                     run_us * 1e-3, job.reason().c_str());
  }
  if (merged && parts_.exchange != nullptr) parts_.exchange->afterMapChange(parts_.mapper, now_us);
}

void RtLoop::serviceJobs(core::TimestampUs now_us) {
  core::DeltaMapper& mapper = *parts_.mapper;
  if (parts_.worker == nullptr) {
    if (mapper.phase() != core::DeltaMapperPhase::kJobReady) return;
    if (!mapper.takeJob(inline_job_.get()).isOk()) {
      ++counters_.job_errors;
      return;
    }
    ++counters_.jobs_submitted;
    inline_job_->run();
    const std::uint64_t before = mapper.counters().merges_accepted;
    if (!mapper.applyJob(*inline_job_).isOk()) ++counters_.job_errors;
    ++counters_.jobs_applied;
    recordJob(*inline_job_, before, now_us, 0);
    return;
  }
  DeltaMappingWorker& worker = *parts_.worker;
  if (worker.finished()) {
    const std::uint64_t before = mapper.counters().merges_accepted;
    if (!mapper.applyJob(*worker.job()).isOk()) ++counters_.job_errors;
    ++counters_.jobs_applied;
    recordJob(*worker.job(), before, now_us, worker.stats().last_run_us);
    worker.release();
  }
  if (mapper.phase() == core::DeltaMapperPhase::kJobReady && worker.idle()) {
    if (mapper.takeJob(worker.job()).isOk()) {
      worker.submit();
      ++counters_.jobs_submitted;
    } else {
      ++counters_.job_errors;
    }
  }
}

void RtLoop::finishPendingJob() {
  if (parts_.worker == nullptr) return;
  while (parts_.worker->busy()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (parts_.worker->finished()) serviceJobs(parts_.clock->now());
}

void RtLoop::publishBytes(const char* channel, const std::uint8_t* data, int size) {
  if (size < 0 || parts_.transport == nullptr ||
      !parts_.transport->publish(channel, data, static_cast<std::size_t>(size))) {
    ++counters_.publish_refused;
  }
}

void RtLoop::serviceExchange(core::TimestampUs now_us) {
  if (parts_.transport != nullptr) {
    for (int i = 0; i < options_.max_inbound_per_cycle && parts_.transport->pop(&inbound_); ++i) {
      ++counters_.inbound_messages;
      if (coverage_ != nullptr && onAuctionMessage(inbound_, now_us)) continue;
      if (parts_.exchange != nullptr) {
        parts_.exchange->onMessage(inbound_.channel, inbound_.data, inbound_.size, now_us,
                                   parts_.mapper);
      }
    }
  }
  if (coverage_ != nullptr) {
    // Timeouts also while no scan comes (a laser fault must not stall the team's auction).
    if (coverage_started_) coverage_->auction().tick(now_us);
    flushAuction(now_us);
  }
  if (parts_.exchange == nullptr) return;
  parts_.exchange->poll(parts_.mapper, now_us);
  if (parts_.transport != nullptr) {
    counters_.exchange_messages_out +=
        static_cast<std::uint64_t>(parts_.exchange->drainTo(parts_.transport));
  }
}

void RtLoop::publishPose(core::TimestampUs now_us) {
  if (!have_scan_ || parts_.transport == nullptr) return;
  if (!due(now_us, options_.loop.pose_period_s, &pose_due_us_)) return;
  const core::TrackingEstimate& e = parts_.mapper->estimate();
  const std::int8_t state =
      e.state == core::TrackingState::kTracking ? deltamap::pose_t::TRACKING_OK
      : e.state == core::TrackingState::kLost   ? deltamap::pose_t::TRACKING_LOST
                                                : deltamap::pose_t::TRACKING_INITIALISING;
  const float quality = e.corrected ? static_cast<float>(std::clamp(e.quality, 0.0, 1.0)) : -1.0f;
  const int size =
      encodePose(options_.robot_id, pose_seq_, scan_.stamp_us, e.T_map_robot.x_m, e.T_map_robot.y_m,
                 e.T_map_robot.theta_rad, quality, state, pose_buffer_, sizeof(pose_buffer_));
  if (size > 0) ++pose_seq_;
  publishBytes(pose_channel_.c_str(), pose_buffer_, size);
  ++counters_.poses_published;
}

void RtLoop::publishStatus(core::TimestampUs now_us) {
  if (!due(now_us, options_.loop.status_period_s, &status_due_us_)) return;
  const Slots& s = *slots_;
  const core::DeltaMapper& m = *parts_.mapper;
  const core::DeltaMapperCounters& c = m.counters();
  auto set = [this](int slot, std::int64_t v) { status_.set(slot, v); };
  auto u = [](std::uint64_t v) { return static_cast<std::int64_t>(v); };
  set(s.scans, u(c.scans));
  set(s.scans_rejected, u(c.scans_rejected));
  set(s.scans_without_odometry, u(c.scans_without_odometry));
  set(s.lost_scans, u(c.lost_scans));
  set(s.stored_scans, u(c.stored_scans));
  set(s.jobs_started, u(c.jobs_started));
  set(s.merges_accepted, u(c.merges_accepted));
  set(s.merges_refused, u(c.merges_refused));
  set(s.peer_tiles_merged, u(c.peer_tiles_merged));
  const hal::LaserStats ls = parts_.laser->stats();
  set(s.laser_timeouts, u(counters_.laser_timeouts));
  set(s.laser_unavailable, u(counters_.laser_unavailable));
  set(s.laser_faults, u(counters_.laser_faults));
  set(s.laser_crc_errors, u(ls.crc_errors));
  set(s.laser_framing_errors, u(ls.framing_errors));
  set(s.laser_reinitialisations, u(ls.reinitialisations));
  const hal::BaseStats bs = parts_.base->stats();
  set(s.base_faults, u(counters_.base_faults));
  set(s.base_checksum_errors, u(bs.checksum_errors));
  set(s.base_reconnects, u(bs.reconnects));
  set(s.commands, u(counters_.commands));
  set(s.stops_lost, u(counters_.stops_lost));
  set(s.stale_scans, u(counters_.stale_scans));
  set(s.watchdog_stops, parts_.supervisor ? u(parts_.supervisor->watchdogStops()) : 0);
  if (parts_.transport != nullptr) {
    const TransportStats ts = parts_.transport->stats();
    set(s.inbound_dropped, u(ts.inbound_dropped));
    set(s.inbound_oversized, u(ts.inbound_oversized));
    set(s.outbound_dropped, u(ts.outbound_dropped));
    set(s.publish_errors, u(ts.publish_errors));
  }
  set(s.publish_refused, u(counters_.publish_refused));
  if (parts_.snapshots != nullptr) {
    const SnapshotWriterStats ss = parts_.snapshots->stats();
    set(s.snapshots_written, u(ss.written));
    set(s.snapshots_failed, u(ss.failed));
    set(s.snapshots_busy, u(counters_.snapshots_busy));
  }
  set(s.loop_busy_us, counters_.busy_total_us);
  if (parts_.supervisor != nullptr) {
    set(s.cpu_permille, parts_.supervisor->cpuPermille());
    set(s.rss_kb, parts_.supervisor->rssKb());
  }
  set(s.store_capacity, m.store().capacity());
  set(s.match_quality, static_cast<std::int64_t>(std::lround(1000.0 * m.estimate().quality)));
  set(s.busy_max_us, busy_window_max_us_);
  busy_window_max_us_ = 0;
  set(s.job_verdict, last_job_.verdict);
  set(s.job_scans, last_job_.scans);
  set(s.job_acceptance, static_cast<std::int64_t>(std::lround(1000.0 * last_job_.acceptance)));
  set(s.job_age_ms, last_job_.verdict == 0 ? 0 : (now_us - last_job_.finished_us) / 1000);
  set(s.job_run_ms, last_job_.run_us / 1000);
  if (coverage_ != nullptr) {
    const core::CoverageMotionStats& cs = coverage_->stats();
    const core::AuctionCounters& ac = coverage_->auction().counters();
    if (parts_.log != nullptr && due(now_us, 30.0, &coverage_log_due_us_)) {
      parts_.log->post(
          "coverage: %s, holding %d, driving %llu scans; auction: epochs run %llu, goals "
          "announced %llu, bids sent %llu, won %llu, ignored %llu, in %llu, out %llu; paths %llu, "
          "abandoned %llu",
          coverage_started_ ? "on" : "not started", coverage_->auction().queueLength(),
          static_cast<unsigned long long>(counters_.coverage_scans),
          static_cast<unsigned long long>(ac.epochs_run),
          static_cast<unsigned long long>(ac.goals_announced),
          static_cast<unsigned long long>(ac.bids_sent),
          static_cast<unsigned long long>(ac.goals_won),
          static_cast<unsigned long long>(ac.messages_ignored),
          static_cast<unsigned long long>(counters_.auction_in),
          static_cast<unsigned long long>(counters_.auction_out),
          static_cast<unsigned long long>(cs.paths_planned),
          static_cast<unsigned long long>(cs.goals_abandoned));
    }
    set(s.cov_started, u(cs.goals_started));
    set(s.cov_reached, u(cs.goals_reached + cs.goals_covered));
    set(s.cov_abandoned, u(cs.goals_abandoned));
    set(s.cov_held, coverage_->auction().queueLength());
    set(s.auc_in, u(counters_.auction_in));
    set(s.auc_won, u(ac.goals_won));
  }
  if (parts_.exchange != nullptr) {
    struct Context {
      RtLoop* loop;
      int k;
    } context{this, 0};
    parts_.exchange->forEachCounter(
        [](void* p, const char*, std::uint64_t value) {
          auto* ctx = static_cast<Context*>(p);
          const Slots& slots = *ctx->loop->slots_;
          if (ctx->k < slots.exchange_count && slots.exchange[ctx->k] >= 0) {
            ctx->loop->status_.set(slots.exchange[ctx->k], static_cast<std::int64_t>(value));
          }
          ++ctx->k;
        },
        &context);
  }
  const int size = status_.encode(mode(), static_cast<float>(m.changeDetector().average()),
                                  static_cast<std::int32_t>(m.store().size()), now_us - start_us_,
                                  now_us, status_buffer_.get(), kStatusBufferBytes);
  publishBytes(status_channel_.c_str(), status_buffer_.get(), size);
  ++counters_.statuses_published;
}

void RtLoop::maybeSnapshot(core::TimestampUs now_us) {
  if (parts_.snapshots == nullptr || options_.snapshot_period_s <= 0.0 || !initialized_ ||
      !have_scan_) {
    return;
  }
  if (last_snapshot_us_ < 0) last_snapshot_us_ = now_us;  // the first one a period after start
  if (static_cast<double>(now_us - last_snapshot_us_) < options_.snapshot_period_s * 1e6) return;
  const bool tracking = parts_.mapper->estimate().state == core::TrackingState::kTracking;
  if (parts_.snapshots->capture(*parts_.mapper, now_us, scan_odometry_pose_, tracking)) {
    ++counters_.snapshots_captured;
    last_snapshot_us_ = now_us;
  } else {
    ++counters_.snapshots_busy;
  }
}

void RtLoop::runOnce() {
  ++counters_.cycles;
  const core::Status got =
      parts_.laser->next(&scan_, static_cast<std::int64_t>(options_.loop.scan_wait_ms) * 1000);
  const core::TimestampUs now_us = parts_.clock->now();
  if (parts_.heartbeat) parts_.heartbeat->busy_since_us.store(now_us, std::memory_order_release);
  if (got.isOk()) {
    onScan(now_us);
  } else {
    onLaserMissing(got, now_us);
    drainOdometry(now_us);
  }
  serviceJobs(now_us);
  serviceExchange(now_us);
  if (got.isOk()) publishPose(now_us);
  publishStatus(now_us);
  maybeSnapshot(now_us);
  const std::int64_t busy_us = parts_.clock->now() - now_us;
  if (got.isOk()) {
    counters_.busy_total_us += busy_us;
    counters_.busy_max_us = std::max(counters_.busy_max_us, busy_us);
    busy_window_max_us_ = std::max(busy_window_max_us_, busy_us);
  }
  if (parts_.heartbeat) {
    parts_.heartbeat->busy_since_us.store(-1, std::memory_order_release);
    parts_.heartbeat->cycles.fetch_add(1, std::memory_order_relaxed);
  }
}

void RtLoop::run(const std::atomic<bool>* stop) {
  while (!stop->load(std::memory_order_relaxed)) runOnce();
}

void RtLoop::stopBase() {
  stopped_for_good_ = true;
  ensureStopped("shutdown");
}

}  // namespace deltamap::daemon
