#include "hal/p2os/p2os_driver.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace deltamap::hal {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

}  // namespace

core::Status P2osDriverOptions::validate() const {
  const core::Status conv = conversion.validate();
  if (!conv.isOk()) return conv;
  if (sync_reply_timeout_us <= 0 || sync_attempts < 3 || probe_attempts < 0 || close_wait_us < 0 ||
      config_timeout_us <= 0) {
    return core::invalidArgument("p2os: handshake timeouts must be > 0 and sync_attempts >= 3");
  }
  if (keepalive_period_us <= 0 || link_timeout_us <= keepalive_period_us) {
    return core::invalidArgument("p2os: keepalive_period_us must be > 0 and < link_timeout_us");
  }
  if (reconnect_backoff_min_us <= 0 || reconnect_backoff_max_us < reconnect_backoff_min_us) {
    return core::invalidArgument("p2os: reconnect backoff must satisfy 0 < min <= max");
  }
  if (command_spacing_us < 0 || poll_slice_us <= 0) {
    return core::invalidArgument("p2os: command_spacing_us >= 0 and poll_slice_us > 0");
  }
  if (!(max_v_mps > 0.0) || !(max_w_radps > 0.0)) {
    return core::invalidArgument("p2os: max_v_mps and max_w_radps must be > 0");
  }
  if (switch_to_baud != 0 && p2os::hostBaudRateToCode(switch_to_baud) < 0) {
    return core::invalidArgument("p2os: switch_to_baud must be 0 or 9600..115200");
  }
  return core::Status::ok();
}

P2osDriver::P2osDriver(SerialPort* port, Clock* clock, const P2osDriverOptions& options)
    : port_(port),
      clock_(clock),
      options_(options),
      parser_(rx_buffer_.data(), rx_buffer_.size()),
      integrator_(options.conversion),
      conversion_(options.conversion) {}

P2osDriver::~P2osDriver() { shutdown(); }

void P2osDriver::sleepFor(std::int64_t us) {
  if (us > 0) clock_->sleepUntil(clock_->now() + us);
}

bool P2osDriver::sendPacket(const std::uint8_t* data, std::size_t size) {
  const core::TimestampUs earliest = last_send_us_ + options_.command_spacing_us;
  if (clock_->now() < earliest) clock_->sleepUntil(earliest);
  const core::Status s = port_->write(data, size);
  last_send_us_ = clock_->now();
  if (!s.isOk()) {
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++counters_.write_errors;
    return false;
  }
  return true;
}

bool P2osDriver::sendCommand(std::uint8_t command) {
  std::array<std::uint8_t, p2os::kMaxPacketBytes> packet{};
  std::size_t n = 0;
  if (p2os::encodeCommand(command, packet.data(), packet.size(), &n) != p2os::CodecStatus::kOk) {
    return false;
  }
  return sendPacket(packet.data(), n);
}

bool P2osDriver::sendInt(std::uint8_t command, int value) {
  std::array<std::uint8_t, p2os::kMaxPacketBytes> packet{};
  std::size_t n = 0;
  if (p2os::encodeIntCommand(command, value, packet.data(), packet.size(), &n) !=
      p2os::CodecStatus::kOk) {
    return false;
  }
  return sendPacket(packet.data(), n);
}

bool P2osDriver::sendSetPoint(const SetPoint& sp) {
  bool ok = true;
  if (sp.stop) {
    ok = sendCommand(p2os::kStop);
  } else if (options_.use_vel2) {
    // Wheel separation implied by DiffConvFactor: w = (R - L) / 2 * diff -> R - L = 2 w / diff.
    const double half_diff_mmps = sp.w_radps / conversion_.diff_conv_factor;
    const double v_mmps = sp.v_mps * 1000.0;
    std::array<std::uint8_t, p2os::kMaxPacketBytes> packet{};
    std::size_t n = 0;
    ok = p2os::encodeVel2Command(v_mmps - half_diff_mmps, v_mmps + half_diff_mmps,
                                 conversion_.vel2_divisor, options_.vel2_style, packet.data(),
                                 packet.size(), &n) == p2os::CodecStatus::kOk &&
         sendPacket(packet.data(), n);
  } else {
    const int vel_mmps = static_cast<int>(std::lround(sp.v_mps * 1000.0));
    const int rvel_degps = static_cast<int>(std::lround(sp.w_radps * kRadToDeg));
    ok = sendInt(p2os::kVel, vel_mmps) && sendInt(p2os::kRVel, rvel_degps);
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  ++counters_.commands_sent;
  return ok;
}

bool P2osDriver::readSome(std::int64_t timeout_us) {
  std::size_t space = 0;
  std::uint8_t* dst = parser_.writePointer(&space);
  const long n = port_->read(dst, space, std::max<std::int64_t>(timeout_us, 0));
  if (n < 0) {
    port_vanished_ = true;
    return false;
  }
  parser_.commit(static_cast<std::size_t>(n));
  return n > 0;
}

bool P2osDriver::waitPacket(core::TimestampUs deadline, p2os::PacketView* packet) {
  for (;;) {
    if (parser_.next(packet)) return true;
    const core::TimestampUs now = clock_->now();
    if (now >= deadline || stop_requested_.load()) return false;
    readSome(std::min<std::int64_t>(deadline - now, options_.poll_slice_us));
    if (port_vanished_) return false;
  }
}

core::Status P2osDriver::handshake(int attempts, p2os::RobotIdentity* identity_out) {
  port_->flush();
  parser_.reset();
  int step = 0;
  int closes = 0;
  p2os::RobotIdentity identity;
  for (int attempt = 0; attempt < attempts && step < 3; ++attempt) {
    if (stop_requested_.load()) return core::Status(core::StatusCode::kUnavailable, "stopped");
    if (!sendCommand(static_cast<std::uint8_t>(step))) {
      return core::Status(core::StatusCode::kIoError, "p2os: cannot write to the serial port");
    }
    p2os::PacketView packet;
    const core::TimestampUs deadline = clock_->now() + options_.sync_reply_timeout_us;
    bool answered = false;
    while (!answered && waitPacket(deadline, &packet)) {
      const std::uint8_t type = packet.type();
      if (type == step) {
        if (step == 2) {
          if (p2os::parseSync2Reply(packet.data, packet.size, &identity) !=
              p2os::CodecStatus::kOk) {
            step = 0;  // malformed identity: start over
            answered = true;
            break;
          }
        }
        ++step;
        answered = true;
      } else if (type <= 2) {
        // Out-of-sequence echo (ARIA): restart at SYNC0.
        std::lock_guard<std::mutex> lock(state_mutex_);
        ++counters_.out_of_sequence;
        step = 0;
        answered = true;
      } else {
        // Any other packet: the robot is still open from a previous session (P2OS-ros):
        // CLOSE, wait, flush, restart at SYNC0.
        {
          std::lock_guard<std::mutex> lock(state_mutex_);
          ++counters_.stale_sessions_closed;
        }
        sendCommand(p2os::kClose);
        sleepFor(options_.close_wait_us);
        port_->flush();
        parser_.reset();
        step = 0;
        answered = true;
        // The robot answered: closing it does not use up an attempt (at most 3 times).
        if (++closes <= 3) --attempt;
      }
    }
    if (port_vanished_) {
      return core::Status(core::StatusCode::kUnavailable, "p2os: serial device vanished");
    }
    if (!answered) {
      std::lock_guard<std::mutex> lock(state_mutex_);
      ++counters_.sync_timeouts;
      step = 0;
    }
  }
  if (step < 3) {
    return core::Status(core::StatusCode::kUnavailable,
                        "p2os: no SYNC answer from the robot after " + std::to_string(attempts) +
                            " attempts at " + std::to_string(port_->baud()) + " baud");
  }
  *identity_out = identity;
  return core::Status::ok();
}

core::Status P2osDriver::connect() {
  if (port_vanished_ || !port_->isOpen()) {
    const core::Status reopened = port_->reopen();
    if (!reopened.isOk()) return reopened;
    port_vanished_ = false;
  }
  if (connect_baud_ == 0) connect_baud_ = port_->baud();
  // First the current rate (the one that worked last), then the start rate, then the others.
  const int first_baud = port_->baud();
  p2os::RobotIdentity identity;
  core::Status synced = handshake(options_.sync_attempts, &identity);
  if (!synced.isOk() && synced.code() == core::StatusCode::kUnavailable &&
      options_.probe_attempts > 0 && !port_vanished_ && !stop_requested_.load()) {
    // A robot left open by a killed client after HOSTBAUD still talks at that rate: probe the
    // other rates (P2OS-ros order) and resync there.
    const int probe_bauds[] = {connect_baud_, 9600, 38400, 19200, 115200, 57600};
    int tried[6] = {first_baud, 0, 0, 0, 0, 0};
    int tried_count = 1;
    for (int baud : probe_bauds) {
      if (std::find(tried, tried + tried_count, baud) != tried + tried_count) continue;
      tried[tried_count++] = baud;
      if (stop_requested_.load() || port_vanished_) break;
      if (!port_->setBaud(baud).isOk()) continue;
      {
        std::lock_guard<std::mutex> lock(state_mutex_);
        ++counters_.baud_probes;
      }
      if (handshake(options_.probe_attempts, &identity).isOk()) {
        synced = core::Status::ok();
        break;
      }
    }
    if (!synced.isOk()) {
      port_->setBaud(connect_baud_);
      synced = core::Status(core::StatusCode::kUnavailable,
                            synced.message() + " (also probed 9600..115200 baud)");
    }
  }
  if (!synced.isOk()) return synced;

  p2os::ConversionOptions conversion = options_.conversion;
  if (options_.conversion_from_robot) {
    p2os::ConversionOptions from_robot;
    if (p2os::ConversionOptions::forRobot(identity.robot_class.view(), identity.subclass.view(),
                                          &from_robot)) {
      from_robot.max_step_mm = options_.conversion.max_step_mm;
      from_robot.max_step_rad = options_.conversion.max_step_rad;
      conversion = from_robot;
    }
  }
  sendCommand(p2os::kOpen);

  p2os::ConfigPac config;
  bool have_config = false;
  if (options_.request_config) {
    sendInt(p2os::kConfig, 1);
    p2os::PacketView packet;
    const core::TimestampUs deadline = clock_->now() + options_.config_timeout_us;
    while (!have_config && waitPacket(deadline, &packet)) {
      if (packet.type() == p2os::kTypeConfig) {
        have_config =
            p2os::parseConfigPac(packet.data, packet.size, &config) == p2os::CodecStatus::kOk;
      }
    }
  }

  if (options_.switch_to_baud != 0 && have_config && config.reset_baud == 2 &&
      options_.switch_to_baud != port_->baud()) {
    // ARIA asyncConnectHandler state 4: HOSTBAUD, switch our side, PULSE, expect a packet.
    const int old_baud = port_->baud();
    sendInt(p2os::kHostBaud, p2os::hostBaudRateToCode(options_.switch_to_baud));
    sleepFor(10000);
    bool switched = port_->setBaud(options_.switch_to_baud).isOk();
    if (switched) {
      parser_.reset();
      sendCommand(p2os::kPulse);
      p2os::PacketView packet;
      switched = waitPacket(clock_->now() + 900000, &packet);
      if (!switched) port_->setBaud(old_baud);
    }
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++(switched ? counters_.baud_switches : counters_.baud_switch_failures);
  }

  sendInt(p2os::kEnable, 1);
  integrator_.setOptions(conversion);
  link_ = LinkState::kConnected;
  last_packet_us_ = clock_->now();
  {
    std::lock_guard<std::mutex> lock(command_mutex_);
    set_point_dirty_ = true;  // re-send the current command on the new session
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  identity_ = identity;
  if (have_config) {
    config_ = config;
    have_config_ = true;
  }
  conversion_ = conversion;
  parser_counters_ = parser_.counters();
  status_.connected = true;
  return core::Status::ok();
}

bool P2osDriver::handlePacket(const p2os::PacketView& packet) {
  const std::uint8_t type = packet.type();
  if (type <= p2os::kSync2) {
    // A SYNC echo while connected: the robot lost the session (reset, power cycle) and is
    // answering our PULSE as SYNC0. Only a new handshake helps.
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++counters_.session_losses;
    return false;
  }
  last_packet_us_ = clock_->now();
  if (p2os::isSipType(type)) {
    p2os::Sip sip;
    if (p2os::parseSip(packet.data, packet.size, &sip) != p2os::CodecStatus::kOk) {
      std::lock_guard<std::mutex> lock(state_mutex_);
      ++counters_.sip_errors;
      return true;
    }
    core::Odometry odometry;
    odometry.stamp_us = last_packet_us_;
    const p2os::OdometryUpdate update = integrator_.update(sip, &odometry);
    {
      std::lock_guard<std::mutex> lock(state_mutex_);
      ++counters_.sips;
      if (update == p2os::OdometryUpdate::kDiscontinuity) ++counters_.discontinuities;
      status_.motors_enabled = sip.motorsEnabled();
      status_.left_stall = sip.leftStall();
      status_.right_stall = sip.rightStall();
      status_.bumpers = sip.bumpers();
      status_.battery_v = sip.batteryVolts();
      status_.connected = true;
    }
    bool dropped = false;
    {
      std::lock_guard<std::mutex> lock(odometry_mutex_);
      odometry_ring_[odometry_head_] = odometry;
      odometry_head_ = (odometry_head_ + 1) % kOdometryRing;
      if (odometry_count_ == kOdometryRing) {
        dropped = true;  // the oldest unread sample was overwritten
      } else {
        ++odometry_count_;
      }
    }
    odometry_cv_.notify_all();
    if (dropped) {
      std::lock_guard<std::mutex> lock(state_mutex_);
      ++counters_.odometry_dropped;
    }
    return true;
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (type == p2os::kTypeConfig) {
    p2os::ConfigPac config;
    if (p2os::parseConfigPac(packet.data, packet.size, &config) == p2os::CodecStatus::kOk) {
      config_ = config;
      have_config_ = true;
    }
  } else {
    ++counters_.other_packets;
  }
  return true;
}

void P2osDriver::markDisconnected() {
  link_ = LinkState::kDisconnected;
  integrator_.reanchor();
  std::lock_guard<std::mutex> lock(state_mutex_);
  status_.connected = false;
  status_.motors_enabled = false;
}

void P2osDriver::run() {
  backoff_us_ = options_.reconnect_backoff_min_us;
  while (!stop_requested_.load()) {
    if (link_ == LinkState::kDisconnected) {
      const core::TimestampUs now = clock_->now();
      if (now < next_reconnect_us_) {
        sleepFor(std::min<std::int64_t>(next_reconnect_us_ - now, options_.poll_slice_us));
        continue;
      }
      {
        std::lock_guard<std::mutex> lock(state_mutex_);
        ++stats_.reconnects;
      }
      if (connect().isOk()) {
        backoff_us_ = options_.reconnect_backoff_min_us;
      } else {
        next_reconnect_us_ = clock_->now() + backoff_us_;
        backoff_us_ = std::min(backoff_us_ * 2, options_.reconnect_backoff_max_us);
      }
      continue;
    }

    readSome(options_.poll_slice_us);
    p2os::PacketView packet;
    bool session_alive = true;
    while (session_alive && parser_.next(&packet)) session_alive = handlePacket(packet);
    {
      std::lock_guard<std::mutex> lock(state_mutex_);
      parser_counters_ = parser_.counters();
    }
    const core::TimestampUs now = clock_->now();
    if (!session_alive || port_vanished_ || now - last_packet_us_ > options_.link_timeout_us) {
      if (session_alive) {
        std::lock_guard<std::mutex> lock(state_mutex_);
        ++stats_.timeouts;
      }
      markDisconnected();
      next_reconnect_us_ = now;
      continue;
    }

    if (transmit_paused_.load()) continue;
    SetPoint sp;
    bool dirty = false;
    {
      std::lock_guard<std::mutex> lock(command_mutex_);
      sp = set_point_;
      dirty = set_point_dirty_;
      set_point_dirty_ = false;
    }
    if (dirty) {
      sendSetPoint(sp);
    } else if (now - last_send_us_ >= options_.keepalive_period_us) {
      // Feed the watchdog: re-send a moving command (ARIA), else PULSE.
      if (!sp.stop && (sp.v_mps != 0.0 || sp.w_radps != 0.0)) {
        sendSetPoint(sp);
      } else {
        sendCommand(p2os::kPulse);
      }
      std::lock_guard<std::mutex> lock(state_mutex_);
      ++counters_.keepalives;
    }
  }
}

core::Status P2osDriver::start() {
  if (running_.load()) return core::Status::ok();
  const core::Status valid = options_.validate();
  if (!valid.isOk()) return valid;
  stop_requested_.store(false);
  const core::Status connected = connect();
  if (!connected.isOk()) return connected;
  running_.store(true);
  thread_ = std::thread([this] { run(); });
  return core::Status::ok();
}

void P2osDriver::shutdown() {
  if (running_.load()) {
    stop_requested_.store(true);
    if (thread_.joinable()) thread_.join();
    running_.store(false);
  }
  if (link_ == LinkState::kConnected) {
    // P2OS-ros Shutdown: stop, disable the motors, close the session.
    sendCommand(p2os::kStop);
    sendInt(p2os::kEnable, 0);
    sendCommand(p2os::kClose);
    markDisconnected();
  }
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    parser_counters_ = parser_.counters();
  }
  std::lock_guard<std::mutex> lock(odometry_mutex_);
  odometry_cv_.notify_all();
}

core::Status P2osDriver::next(core::Odometry* odometry, std::int64_t timeout_us) {
  const core::TimestampUs deadline = clock_->now() + timeout_us;
  std::unique_lock<std::mutex> lock(odometry_mutex_);
  for (;;) {
    if (odometry_count_ > 0) {
      const std::size_t oldest = (odometry_head_ + kOdometryRing - odometry_count_) % kOdometryRing;
      *odometry = odometry_ring_[oldest];
      --odometry_count_;
      return core::Status::ok();
    }
    const core::TimestampUs now = clock_->now();
    if (now >= deadline || !running_.load()) break;
    // Bounded waits: the clock may be simulated, so never trust a single long wait.
    odometry_cv_.wait_for(lock, std::chrono::microseconds(std::min<std::int64_t>(
                                    deadline - now, options_.poll_slice_us)));
  }
  return core::Status(core::StatusCode::kTimeout, "no odometry");
}

BaseStatus P2osDriver::status() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return status_;
}

core::Status P2osDriver::command(double v_mps, double w_radps) {
  if (!std::isfinite(v_mps) || !std::isfinite(w_radps)) {
    return core::invalidArgument("p2os: velocity command must be finite");
  }
  std::lock_guard<std::mutex> lock(command_mutex_);
  set_point_.v_mps = std::clamp(v_mps, -options_.max_v_mps, options_.max_v_mps);
  set_point_.w_radps = std::clamp(w_radps, -options_.max_w_radps, options_.max_w_radps);
  set_point_.stop = false;
  set_point_dirty_ = true;
  return core::Status::ok();
}

core::Status P2osDriver::stop() {
  std::lock_guard<std::mutex> lock(command_mutex_);
  set_point_ = SetPoint{0.0, 0.0, true};
  set_point_dirty_ = true;
  return core::Status::ok();
}

BaseStats P2osDriver::stats() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  const p2os::StreamCounters& parser = parser_counters_;
  BaseStats s = stats_;
  s.packets = parser.packets;
  s.checksum_errors = parser.checksum_errors;
  s.framing_errors = parser.count_errors + counters_.sip_errors;
  return s;
}

P2osCounters P2osDriver::counters() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  P2osCounters c = counters_;
  c.skipped_bytes = parser_counters_.skipped_bytes;
  return c;
}

p2os::RobotIdentity P2osDriver::identity() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return identity_;
}

bool P2osDriver::config(p2os::ConfigPac* out) const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (have_config_) *out = config_;
  return have_config_;
}

p2os::ConversionOptions P2osDriver::conversion() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return conversion_;
}

}  // namespace deltamap::hal
