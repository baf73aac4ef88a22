#include "simulator/world_server/world_server.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <thread>

#include "hal/files/ros_map.h"
#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/conversions.h"
#include "simulator/world_server/truth_channels.h"

namespace deltamap::sim {
namespace {

using core::Status;
using core::TimestampUs;

constexpr std::size_t kScanBufferBytes = 4096;  // laser_scan_t: 401 beams take ~2.1 kB
constexpr std::size_t kSmallBufferBytes = 256;  // odometry_t, sim_clock_t
constexpr double kBatteryV = 12.5;

Status ioError(const std::string& message) { return Status(core::StatusCode::kIoError, message); }

void hms(double s, char* out, std::size_t size) {
  const long t = static_cast<long>(std::max(0.0, s));
  std::snprintf(out, size, "%02ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
}

}  // namespace

Status WorldServerOptions::validate() const {
  if (!(std::isfinite(speed) && speed > 0.0 && speed <= 1e6)) {
    return core::invalidArgument("speed must be a real-time multiple in (0, 1e6]");
  }
  if (serial && speed != 1.0) {
    return core::invalidArgument(
        "--serial runs in real time (the emulators run on the wall clock): speed must be 1");
  }
  if (!(std::isfinite(duration_s) && duration_s >= 0.0)) {
    return core::invalidArgument("duration must be >= 0 s (0: until stopped)");
  }
  if (prefix.empty()) return core::invalidArgument("channel prefix is empty");
  if (first_robot_id < 0 || first_robot_id > deltamap::header_t::MAX_ROBOT_ID) {
    return core::invalidArgument("first robot id out of 0..255");
  }
  if (!(std::isfinite(clock_period_s) && clock_period_s > 0.0 && clock_period_s <= 10.0)) {
    return core::invalidArgument("clock period must be in (0, 10] s");
  }
  if (!(std::isfinite(max_lag_s) && max_lag_s > 0.0)) {
    return core::invalidArgument("max lag must be > 0 s");
  }
  if (!laser_outages.empty() && !serial) {
    return core::invalidArgument("laser outages need --serial (they close the laser's pty)");
  }
  for (const LaserOutage& o : laser_outages) {
    if (!(std::isfinite(o.start_s) && std::isfinite(o.end_s) && o.start_s >= 0.0 &&
          o.end_s > o.start_s)) {
      return core::invalidArgument("laser outage of " + o.robot + ": need 0 <= start < end");
    }
  }
  if (!(std::isfinite(progress_period_s) && progress_period_s >= 0.0)) {
    return core::invalidArgument("progress period must be >= 0 s");
  }
  if (!(std::isfinite(truth_refresh_period_s) && truth_refresh_period_s > 0.0 &&
        truth_refresh_period_s <= 3600.0)) {
    return core::invalidArgument("truth refresh period must be in (0, 3600] s");
  }
  return Status::ok();
}

// ---------------------------------------------------------------------------------------------
void WorldMotionModel::setWheelSpeeds(double left_mps, double right_mps) {
  std::lock_guard<std::mutex> lock(mutex_);
  cmd_left_mps_ = left_mps;
  cmd_right_mps_ = right_mps;
}

void WorldMotionModel::advance(double /*dt_s*/) {}

core::Pose2 WorldMotionModel::pose() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pose_;
}

void WorldMotionModel::wheelSpeeds(double* left_mps, double* right_mps) const {
  std::lock_guard<std::mutex> lock(mutex_);
  *left_mps = left_mps_;
  *right_mps = right_mps_;
}

bool WorldMotionModel::stalled() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stalled_;
}

void WorldMotionModel::commandedWheelSpeeds(double* left_mps, double* right_mps) const {
  std::lock_guard<std::mutex> lock(mutex_);
  *left_mps = cmd_left_mps_;
  *right_mps = cmd_right_mps_;
}

void WorldMotionModel::update(const core::Pose2& odometry_pose, double left_mps, double right_mps,
                              bool stalled) {
  std::lock_guard<std::mutex> lock(mutex_);
  pose_ = odometry_pose;
  left_mps_ = left_mps;
  right_mps_ = right_mps;
  stalled_ = stalled;
}

// ---------------------------------------------------------------------------------------------
void WorldRangeSource::update(const core::Scan& scan) {
  std::lock_guard<std::mutex> lock(mutex_);
  scan_ = scan;
}

void WorldRangeSource::ranges(core::TimestampUs /*t*/, double angle_min_rad,
                              double angle_increment_rad, int count, float* ranges_m) {
  std::lock_guard<std::mutex> lock(mutex_);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (int k = 0; k < count; ++k) {
    if (scan_.beam_count < 2 || scan_.angle_increment_rad == 0.0) {
      ranges_m[k] = nan;
      continue;
    }
    const double a = angle_min_rad + k * angle_increment_rad;
    const long i = std::lround((a - scan_.angle_min_rad) / scan_.angle_increment_rad);
    if (i < 0 || i >= scan_.beam_count) {
      ranges_m[k] = nan;  // outside the simulated field of view
    } else if (scan_.flags[i] & core::kBeamDazzle) {
      ranges_m[k] = -1.0f;
    } else if (scan_.flags[i] & core::kBeamOverflow) {
      ranges_m[k] = inf;
    } else if (scan_.flags[i] != core::kBeamOk) {
      ranges_m[k] = nan;
    } else {
      ranges_m[k] = scan_.ranges_m[i] >= scan_.range_max_m ? inf : scan_.ranges_m[i];
    }
  }
}

// ---------------------------------------------------------------------------------------------
// One served robot: its LCM publishers and command mailbox, or its emulators, and its CSV.
struct WorldServer::Robot {
  int index = 0;
  int id = 0;
  // LCM mode.
  std::unique_ptr<hal::RawPublisher> scan_publisher;
  std::unique_ptr<hal::RawPublisher> odometry_publisher;
  deltamap::laser_scan_t scan_message{};
  deltamap::odometry_t odometry_message{};
  std::unique_ptr<hal::RawSubscription> command_subscription;
  std::unique_ptr<hal::RawPublisher> truth_publisher;  // null unless publish_truth
  deltamap::pose_t truth_message{};
  deltamap::velocity_command_t decoded{};  // LCM handle thread only
  hal::SeqTracker seq_from_robot;          // LCM handle thread only
  hal::SeqTracker seq_from_others;         // LCM handle thread only
  mutable std::mutex mutex;                // guards the mailbox and stats below
  bool has_command = false;
  double v_mps = 0.0, w_radps = 0.0;
  int timeout_ms = 0;
  bool enable = false;
  CommandStats command_stats;
  // Stepping thread.
  bool moving = false;
  bool motors_enabled = false;
  TimestampUs deadline_us = 0;
  double cmd_v_mps = 0.0, cmd_w_radps = 0.0;
  std::FILE* csv = nullptr;
  // Serial mode.
  std::unique_ptr<WorldRangeSource> ranges;
  std::unique_ptr<WorldMotionModel> motion;
  std::unique_ptr<Lms200Emulator> laser_emulator;
  std::unique_ptr<hal::PtyDevice> base_pty;
  std::unique_ptr<P2osEmulator> base_emulator;
  double separation_m = 1.0;  // wheel separation of the P2OS velocity formulas, m

  // Decodes and checks one CMD_VEL message (LCM handle thread); bad ones are counted, dropped.
  void handleCommand(const std::uint8_t* data, std::size_t size) {
    const Status status = hal::checkedDecode(data, size, &decoded);
    std::lock_guard<std::mutex> lock(mutex);
    hal::LcmLinkStats& link = command_stats.link;
    ++link.received;
    if (!status.isOk()) {
      ++(status.code() == core::StatusCode::kDataLoss ? link.data_loss : link.invalid);
      return;
    }
    if (decoded.target_id != id) {
      ++command_stats.wrong_target;
      return;
    }
    hal::SeqTracker& seq = decoded.header.sender_id == id ? seq_from_robot : seq_from_others;
    if (!seq.accept(decoded.header.seq, &link)) return;
    if (has_command) ++link.overwritten;
    has_command = true;
    v_mps = decoded.v_mps;
    w_radps = decoded.w_radps;
    timeout_ms = decoded.timeout_ms;
    enable = decoded.enable_motors;
    ++link.accepted;
  }
};

// ---------------------------------------------------------------------------------------------
core::Result<std::unique_ptr<WorldServer>> WorldServer::create(const Scenario& scenario,
                                                               std::uint64_t seed,
                                                               const WorldServerOptions& options,
                                                               ::lcm::LCM* lcm) {
  if (Status s = options.validate(); !s) return s;
  if (Status s = scenario.validate(); !s) return s;
  const int n = static_cast<int>(scenario.robots.size());
  if (options.first_robot_id + n - 1 > deltamap::header_t::MAX_ROBOT_ID) {
    return core::invalidArgument("robot ids beyond 255: too many robots for the first id");
  }
  if (!options.serial && (lcm == nullptr || !lcm->good())) {
    return Status(core::StatusCode::kUnavailable, "LCM is not initialised");
  }
  auto team = TeamWorld::create(scenario, seed);
  if (!team) return team.status();
  std::unique_ptr<WorldServer> server(
      new WorldServer(options, std::move(*team), options.serial ? nullptr : lcm));
  if (Status s = server->setUp(); !s) return s;
  return server;
}

WorldServer::WorldServer(const WorldServerOptions& options, std::unique_ptr<TeamWorld> team,
                         ::lcm::LCM* lcm)
    : options_(options), team_(std::move(team)), lcm_(lcm), tty_(isatty(STDERR_FILENO) != 0) {}

WorldServer::~WorldServer() {
  for (auto& r : robots_) {
    if (r->base_emulator) r->base_emulator->stop();
    if (r->laser_emulator) r->laser_emulator->stop();
  }
  for (auto& r : robots_) {
    r->command_subscription.reset();
    if (r->csv != nullptr) std::fclose(r->csv);
    r->csv = nullptr;
  }
}

Status WorldServer::setUp() {
  const Scenario& sc = team_->scenario();
  const double dt = team_->dtS();
  clock_every_ = stepsOf(options_.clock_period_s, dt);
  record_every_ = stepsOf(sc.record_period_s, dt);
  total_steps_ = options_.duration_s > 0.0 ? std::llround(options_.duration_s / dt) : 0;
  real_time_factor_ = static_cast<float>(options_.speed);
  poses_.resize(robotCount());
  for (int i = 0; i < robotCount(); ++i) {
    auto r = std::make_unique<Robot>();
    r->index = i;
    r->id = robotId(i);
    poses_[i] = team_->robot(i).drive->state().pose;
    robots_.push_back(std::move(r));
  }
  if (lcm_ != nullptr) {
    clock_publisher_ = std::make_unique<hal::RawPublisher>(
        lcm_, hal::simClockChannel(options_.prefix), kSmallBufferBytes);
    clock_message_.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
    clock_message_.header.sender_id = deltamap::header_t::WORLD_SERVER_ID;
    if (options_.publish_truth) {
      truth_tiles_ = std::make_unique<TruthTilePublisher>(
          lcm_, simTruthTilesChannel(options_.prefix), team_->world().geometry());
      truth_refresh_every_ = stepsOf(options_.truth_refresh_period_s, dt);
    }
    for (auto& r : robots_) {
      r->scan_publisher = std::make_unique<hal::RawPublisher>(
          lcm_, hal::simRobotChannel(options_.prefix, r->id, hal::kSimScan), kScanBufferBytes);
      r->odometry_publisher = std::make_unique<hal::RawPublisher>(
          lcm_, hal::simRobotChannel(options_.prefix, r->id, hal::kSimOdom), kSmallBufferBytes);
      if (options_.publish_truth) {
        r->truth_publisher = std::make_unique<hal::RawPublisher>(
            lcm_, simTruthPoseChannel(options_.prefix, r->id), kSmallBufferBytes);
        r->truth_message.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
        r->truth_message.header.sender_id = r->id;
        r->truth_message.match_quality = 1.0f;
        r->truth_message.tracking_state = deltamap::pose_t::TRACKING_OK;
      }
      hal::reserveMessage(&r->scan_message);
      hal::reserveMessage(&r->decoded);
      r->scan_message.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
      r->scan_message.header.sender_id = r->id;
      r->odometry_message.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
      r->odometry_message.header.sender_id = r->id;
      const std::string channel = hal::simRobotChannel(options_.prefix, r->id, hal::kSimCmdVel);
      r->command_subscription =
          std::make_unique<hal::RawSubscription>(lcm_, channel, &WorldServer::onCommand, r.get());
      if (!r->command_subscription->ok()) {
        return Status(core::StatusCode::kUnavailable, "cannot subscribe to " + channel);
      }
    }
  }
  if (options_.serial) {
    if (Status s = startSerial(); !s) return s;
  }
  return openOutputs();
}

Status WorldServer::startSerial() {
  const Scenario& sc = team_->scenario();
  for (const LaserOutage& o : options_.laser_outages) {
    int index = -1;
    for (int i = 0; i < robotCount(); ++i) {
      if (robotName(i) == o.robot) index = i;
    }
    if (index < 0) return core::invalidArgument("laser outage: no robot named " + o.robot);
    outage_robot_.push_back(index);
  }
  if (!options_.serial_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options_.serial_dir, ec);
    if (ec) return ioError("cannot create " + options_.serial_dir + ": " + ec.message());
  }
  for (auto& r : robots_) {
    const TeamRobot& hw = team_->robot(r->index);
    r->ranges = std::make_unique<WorldRangeSource>();
    r->motion = std::make_unique<WorldMotionModel>();
    auto pty = hal::PtyDevice::create();
    if (!pty) return Status(pty.status().code(), "base pty: " + pty.status().message());
    r->base_pty = std::move(*pty);
    P2osEmulatorOptions base_options;
    base_options.name = hw.spec.name;
    base_options.sip_cycle_us = core::secondsToUs(sc.odometry_period_s);
    base_options.fault_seed = static_cast<std::uint32_t>(r->id);
    r->separation_m = 2e-3 / base_options.conversion.diff_conv_factor;  // mm/s -> m/s
    r->base_emulator =
        std::make_unique<P2osEmulator>(r->base_pty.get(), &wall_, r->motion.get(), base_options);
    if (!options_.serial_dir.empty()) {
      const std::string base = options_.serial_dir + "/" + hw.spec.name;
      if (Status s = r->base_pty->linkSlave(base + "-base"); !s) return s;
    }
    if (Status s = plugLaser(r.get()); !s) return s;
    if (Status s = r->base_emulator->start(); !s) return s;
  }
  return Status::ok();
}

Status WorldServer::plugLaser(Robot* r) {
  Lms200EmulatorOptions laser_options;
  laser_options.seed = static_cast<std::uint32_t>(r->id);
  laser_options.tx_lookahead_us = 20000;  // a loaded machine must not open inter-byte gaps
  auto laser = Lms200Emulator::create(&wall_, r->ranges.get(), laser_options);
  if (!laser) return Status(laser.status().code(), "laser pty: " + laser.status().message());
  r->laser_emulator = std::move(*laser);
  if (!options_.serial_dir.empty()) {
    const std::string link = options_.serial_dir + "/" + robotName(r->index) + "-laser";
    if (Status s = r->laser_emulator->linkSlave(link); !s) return s;
  }
  r->laser_emulator->start();
  return Status::ok();
}

void WorldServer::applyLaserOutages() {
  const double t_s = core::usToSeconds(team_->nowUs());
  for (std::size_t k = 0; k < outage_robot_.size(); ++k) {
    const LaserOutage& o = options_.laser_outages[k];
    Robot& r = *robots_[outage_robot_[k]];
    const bool out = t_s >= o.start_s && t_s < o.end_s;
    if (out && r.laser_emulator != nullptr) {
      r.laser_emulator.reset();  // stops it, closes the pty, removes the link
      std::fprintf(stderr, "\ndeltamap-world: %.1f s: %s's laser cable pulled (pty closed)\n", t_s,
                   o.robot.c_str());
      std::lock_guard<std::mutex> lock(poses_mutex_);
      ++stats_.laser_unplugs;
    } else if (!out && t_s >= o.end_s && r.laser_emulator == nullptr) {
      const Status s = plugLaser(&r);
      std::fprintf(stderr, "\ndeltamap-world: %.1f s: %s's laser plugged in again%s%s\n", t_s,
                   o.robot.c_str(), s.isOk() ? "" : ": ", s.isOk() ? "" : s.message().c_str());
      std::lock_guard<std::mutex> lock(poses_mutex_);
      ++stats_.laser_replugs;
    }
  }
}

Status WorldServer::openOutputs() {
  if (options_.out_dir.empty()) return Status::ok();
  std::error_code ec;
  std::filesystem::create_directories(options_.out_dir, ec);
  if (ec) return ioError("cannot create " + options_.out_dir + ": " + ec.message());
  // The world at t = 0 (the robots' prior map M0) at once, so robots can be started on it.
  if (Status s = hal::saveRosMap(options_.out_dir + "/world_initial.yaml",
                                 core::toProbabilityGrid(team_->initialTruth()));
      !s) {
    return s;
  }
  for (auto& r : robots_) {
    const std::string path = options_.out_dir + "/robot_" + robotName(r->index) + "_truth.csv";
    r->csv = std::fopen(path.c_str(), "wb");
    if (r->csv == nullptr) return ioError("cannot open " + path + " for writing");
    std::fprintf(r->csv,
                 "t_s,gt_x_m,gt_y_m,gt_theta_rad,odom_x_m,odom_y_m,odom_theta_rad,cmd_v_mps,"
                 "cmd_w_radps,stalled\n");
  }
  record();
  return Status::ok();
}

std::string WorldServer::laserPort(int i) const {
  return robots_[i]->laser_emulator ? robots_[i]->laser_emulator->slavePath() : std::string();
}

std::string WorldServer::basePort(int i) const {
  return robots_[i]->base_pty ? robots_[i]->base_pty->slavePath() : std::string();
}

core::Pose2 WorldServer::truePose(int i) const {
  std::lock_guard<std::mutex> lock(poses_mutex_);
  return poses_[i];
}

CommandStats WorldServer::commandStats(int i) const {
  std::lock_guard<std::mutex> lock(robots_[i]->mutex);
  return robots_[i]->command_stats;
}

WorldServerStats WorldServer::stats() const {
  WorldServerStats s;
  {
    std::lock_guard<std::mutex> lock(poses_mutex_);
    s = stats_;
  }
  for (const auto& r : robots_) {
    if (r->base_emulator) s.odometry_published += r->base_emulator->counters().sips_sent;
  }
  return s;
}

void WorldServer::onCommand(void* robot, const std::uint8_t* data, std::size_t size) {
  static_cast<Robot*>(robot)->handleCommand(data, size);
}

// ---------------------------------------------------------------------------------------------
void WorldServer::applyCommands() {
  const TimestampUs now = team_->nowUs();
  for (auto& r : robots_) {
    if (options_.serial) {
      // P2OS wheel speeds (the emulator's own watchdog zeroes them) to v, w with the wheel
      // separation the P2OS velocity formulas use, so VEL / RVEL are obeyed as commanded.
      double left = 0.0, right = 0.0;
      r->motion->commandedWheelSpeeds(&left, &right);
      r->cmd_v_mps = 0.5 * (left + right);
      r->cmd_w_radps = (right - left) / r->separation_m;
      r->motors_enabled = r->base_emulator->motorsEnabled();
      team_->command(r->index, r->cmd_v_mps, r->cmd_w_radps);
      continue;
    }
    bool fresh = false;
    double v = 0.0, w = 0.0;
    int timeout_ms = 0;
    bool enable = false;
    {
      std::lock_guard<std::mutex> lock(r->mutex);
      if (r->has_command) {
        fresh = true;
        v = r->v_mps;
        w = r->w_radps;
        timeout_ms = r->timeout_ms;
        enable = r->enable;
        r->has_command = false;
      }
    }
    if (fresh) {
      r->motors_enabled = enable;
      r->cmd_v_mps = enable ? v : 0.0;
      r->cmd_w_radps = enable ? w : 0.0;
      r->deadline_us = now + static_cast<TimestampUs>(timeout_ms) * 1000;
      r->moving = r->cmd_v_mps != 0.0 || r->cmd_w_radps != 0.0;
      team_->command(r->index, r->cmd_v_mps, r->cmd_w_radps);
    } else if (r->moving && now >= r->deadline_us) {
      // Commands stopped (simulated time: the robot's loop runs on it): the base stops.
      r->moving = false;
      r->cmd_v_mps = r->cmd_w_radps = 0.0;
      team_->command(r->index, 0.0, 0.0);
      std::lock_guard<std::mutex> lock(r->mutex);
      ++r->command_stats.watchdog_stops;
    }
  }
}

void WorldServer::publishClock(float real_time_factor) {
  if (clock_publisher_ == nullptr) return;
  clock_message_.header.seq = clock_publisher_->nextSeq();
  clock_message_.header.stamp_us = team_->nowUs();
  clock_message_.sim_time_us = team_->nowUs();
  clock_message_.real_time_factor = real_time_factor;
  clock_message_.paused = false;
  if (clock_publisher_->publish(clock_message_).isOk()) {
    ++step_counts_.clock;
  } else {
    ++step_counts_.errors;
  }
}

void WorldServer::serveRobot(int i) {
  Robot& r = *robots_[i];
  const TeamRobot& hw = team_->robot(i);
  if (options_.serial) {
    // The true v, w as wheel speeds of the P2OS formulas' geometry, so the SIP's velocities
    // are the simulated base's.
    const DiffDriveState& st = hw.drive->state();
    const double v_mps = 0.5 * (st.v_left_mps + st.v_right_mps);
    const double w_radps = (st.v_right_mps - st.v_left_mps) / hw.drive->options().wheel_base_m;
    r.motion->update(hw.firmware->pose(), v_mps - 0.5 * w_radps * r.separation_m,
                     v_mps + 0.5 * w_radps * r.separation_m, hw.drive->stalled());
    if (team_->laserDue(i)) {
      team_->simulateScan(i, &scan_);
      r.ranges->update(scan_);
      ++step_counts_.scans;
    }
    return;
  }
  if (team_->odometryDue()) {
    const core::Odometry odometry = team_->odometrySample(i);
    hal::BaseStatus status;
    status.motors_enabled = r.motors_enabled;
    status.left_stall = status.right_stall = hw.drive->stalled();
    status.battery_v = kBatteryV;
    hal::odometryToMessage(odometry, status, &r.odometry_message);
    r.odometry_message.header.seq = r.odometry_publisher->nextSeq();
    if (r.odometry_publisher->publish(r.odometry_message).isOk()) {
      ++step_counts_.odometry;
    } else {
      ++step_counts_.errors;
    }
  }
  if (team_->laserDue(i)) {
    team_->simulateScan(i, &scan_);
    hal::scanToMessage(scan_, &r.scan_message);
    r.scan_message.header.seq = r.scan_publisher->nextSeq();
    if (r.scan_publisher->publish(r.scan_message).isOk()) {
      ++step_counts_.scans;
    } else {
      ++step_counts_.errors;
    }
    if (r.truth_publisher != nullptr) {
      // The pose the scan was simulated from, with the scan's stamp (the robot's clock).
      const core::Pose2& gt = hw.drive->state().pose;
      r.truth_message.header.seq = r.truth_publisher->nextSeq();
      r.truth_message.header.stamp_us = scan_.stamp_us;
      r.truth_message.x_m = gt.x_m;
      r.truth_message.y_m = gt.y_m;
      r.truth_message.theta_rad = core::normalizeAngle(gt.theta_rad);
      if (r.truth_publisher->publish(r.truth_message).isOk()) {
        ++step_counts_.truth;
      } else {
        ++step_counts_.errors;
      }
    }
  }
}

void WorldServer::record() {
  const double t_s = core::usToSeconds(team_->nowUs());
  for (auto& r : robots_) {
    if (r->csv == nullptr) continue;
    const TeamRobot& hw = team_->robot(r->index);
    const core::Pose2& gt = hw.drive->state().pose;
    const core::Pose2& odom = hw.firmware->pose();
    std::fprintf(r->csv, "%.2f,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%.3f,%.3f,%d\n", t_s, gt.x_m, gt.y_m,
                 gt.theta_rad, odom.x_m, odom.y_m, odom.theta_rad, r->cmd_v_mps, r->cmd_w_radps,
                 hw.drive->stalled() ? 1 : 0);
  }
}

void WorldServer::stepOnce() {
  applyCommands();
  MapChange change;
  const bool changed = team_->step(&change);
  std::uint64_t truth_batches = 0, truth_errors = 0;
  if (team_->stepCount() % clock_every_ == 0) publishClock(real_time_factor_);
  if (truth_tiles_ != nullptr) {
    if (changed) truth_tiles_->markChanged(team_->world().slotWindow(change.slot));
    // The whole truth on the first step and every refresh period, the changed tiles at once.
    const bool all = team_->stepCount() == 1 || team_->stepCount() % truth_refresh_every_ == 0;
    if (all || changed) {
      truth_batches = static_cast<std::uint64_t>(
          truth_tiles_->publish(team_->world().truth(), team_->nowUs(), all));
      truth_errors = truth_tiles_->errors() - truth_errors_seen_;
      truth_errors_seen_ = truth_tiles_->errors();
    }
  }
  if (!outage_robot_.empty()) applyLaserOutages();
  for (int i = 0; i < robotCount(); ++i) serveRobot(i);
  if (team_->stepCount() % record_every_ == 0) record();
  sim_us_.store(team_->nowUs(), std::memory_order_release);
  std::lock_guard<std::mutex> lock(poses_mutex_);
  for (int i = 0; i < robotCount(); ++i) poses_[i] = team_->robot(i).drive->state().pose;
  ++stats_.steps;
  stats_.clock_published += step_counts_.clock;
  stats_.scans_published += step_counts_.scans;
  stats_.odometry_published += step_counts_.odometry;
  stats_.truth_poses_published += step_counts_.truth;
  stats_.publish_errors += step_counts_.errors;
  step_counts_ = StepCounts{};
  stats_.truth_tile_batches += truth_batches;
  if (truth_tiles_ != nullptr) stats_.truth_tile_bytes = truth_tiles_->bytes();
  stats_.publish_errors += truth_errors;
  stats_.simulated_s = core::usToSeconds(team_->nowUs());
  stats_.changes = static_cast<int>(team_->forklift().log().size());
}

// ---------------------------------------------------------------------------------------------
Status WorldServer::run(const std::atomic<bool>* stop) {
  const double speed = options_.speed;
  const TimestampUs dt_us = team_->dtUs();
  wall_start_us_ = wall_.now();
  last_progress_us_ = wall_start_us_;
  // Pacing: simulated time = base_sim + speed * (wall - base_wall), both bases moved only when
  // the machine falls more than max_lag_s behind (that wall time is counted as slipped).
  TimestampUs base_wall_us = wall_start_us_;
  TimestampUs base_sim_us = team_->nowUs();
  const TimestampUs max_lag_us = core::secondsToUs(options_.max_lag_s);
  double slipped_s = 0.0;
  // Achieved factor over the last wall second, published in sim_clock_t.
  TimestampUs window_wall_us = wall_start_us_;
  TimestampUs window_sim_us = team_->nowUs();
  while ((stop == nullptr || !stop->load(std::memory_order_relaxed)) &&
         (total_steps_ == 0 || team_->stepCount() < total_steps_)) {
    const TimestampUs next_sim_us = team_->nowUs() + dt_us;
    const TimestampUs due_wall_us =
        base_wall_us +
        static_cast<TimestampUs>(static_cast<double>(next_sim_us - base_sim_us) / speed);
    TimestampUs now_wall_us = wall_.now();
    if (due_wall_us > now_wall_us) {
      // Short naps keep a stop request prompt at slow speeds.
      std::this_thread::sleep_for(
          std::chrono::microseconds(std::min<TimestampUs>(due_wall_us - now_wall_us, 50000)));
      continue;
    }
    if (now_wall_us - due_wall_us > max_lag_us) {
      slipped_s += core::usToSeconds(now_wall_us - due_wall_us);
      base_wall_us = now_wall_us;
      base_sim_us = team_->nowUs();
    }
    stepOnce();
    if (now_wall_us - window_wall_us >= 1000000) {
      real_time_factor_ = static_cast<float>(static_cast<double>(team_->nowUs() - window_sim_us) /
                                             (now_wall_us - window_wall_us));
      window_wall_us = now_wall_us;
      window_sim_us = team_->nowUs();
    }
    {
      std::lock_guard<std::mutex> lock(poses_mutex_);
      stats_.wall_s = core::usToSeconds(now_wall_us - wall_start_us_);
      stats_.slipped_s = slipped_s;
      stats_.achieved_speed = stats_.wall_s > 0.0 ? stats_.simulated_s / stats_.wall_s : 0.0;
    }
    const TimestampUs progress_every_us = options_.progress_period_s > 0.0
                                              ? core::secondsToUs(options_.progress_period_s)
                                          : tty_ ? 500000
                                                 : 10000000;
    if (options_.progress && now_wall_us - last_progress_us_ >= progress_every_us) {
      last_progress_us_ = now_wall_us;
      printProgress(false);
    }
  }
  {
    std::lock_guard<std::mutex> lock(poses_mutex_);
    stats_.wall_s = core::usToSeconds(wall_.now() - wall_start_us_);
    stats_.achieved_speed = stats_.wall_s > 0.0 ? stats_.simulated_s / stats_.wall_s : 0.0;
  }
  if (options_.progress) printProgress(true);
  return writeOutputs();
}

void WorldServer::printProgress(bool final) {
  const WorldServerStats s = stats();
  char sim_txt[32], total_txt[32], eta_txt[32];
  hms(s.simulated_s, sim_txt, sizeof(sim_txt));
  const double total_s = core::usToSeconds(total_steps_ * team_->dtUs());
  hms(total_s, total_txt, sizeof(total_txt));
  const double eta_s =
      s.achieved_speed > 0.0 ? std::max(0.0, total_s - s.simulated_s) / s.achieved_speed : 0.0;
  hms(eta_s, eta_txt, sizeof(eta_txt));
  std::fprintf(stderr,
               "%sworld sim %s / %s  %.1fx (asked %.1fx, slipped %.1f s)  ETA %s  scans %llu "
               "odom %llu changes %d ",
               tty_ && !final ? "\r" : "", sim_txt, total_steps_ > 0 ? total_txt : "--:--:--",
               s.achieved_speed, options_.speed, s.slipped_s, total_steps_ > 0 ? eta_txt : "-",
               static_cast<unsigned long long>(s.scans_published),
               static_cast<unsigned long long>(s.odometry_published), s.changes);
  if (final || !tty_) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

Status WorldServer::writeOutputs() {
  if (options_.out_dir.empty()) return Status::ok();
  for (auto& r : robots_) {
    if (r->csv != nullptr && std::fflush(r->csv) != 0) {
      return ioError("cannot write the ground-truth CSV of " + robotName(r->index));
    }
  }
  std::string changes = kChangesCsvHeader;
  char line[256];
  const auto& log = team_->forklift().log();
  for (std::size_t c = 0; c < log.size(); ++c) {
    formatChangeRow(static_cast<int>(c), log[c], line, sizeof(line));
    changes += line;
  }
  const std::string changes_path = options_.out_dir + "/changes.csv";
  std::FILE* f = std::fopen(changes_path.c_str(), "wb");
  if (f == nullptr) return ioError("cannot open " + changes_path + " for writing");
  const bool written = std::fwrite(changes.data(), 1, changes.size(), f) == changes.size();
  if (std::fclose(f) != 0 || !written) return ioError("cannot write " + changes_path);
  const core::ProbabilityGrid truth = core::toProbabilityGrid(team_->world().truth());
  return hal::saveRosMap(options_.out_dir + "/world_truth.yaml", truth);
}

}  // namespace deltamap::sim
