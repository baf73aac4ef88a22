#include "simulator/devices/p2os_emulator.h"

#include <algorithm>
#include <cmath>

namespace deltamap::sim {
namespace p2os = hal::p2os;
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::size_t kMaxReceivedLog = 8192;

}  // namespace

P2osMotionModel::~P2osMotionModel() = default;

IdealDiffDriveModel::IdealDiffDriveModel(core::Pose2 start, double wheel_separation_m)
    : pose_(start), separation_m_(wheel_separation_m) {}

void IdealDiffDriveModel::setWheelSpeeds(double left_mps, double right_mps) {
  std::lock_guard<std::mutex> lock(mutex_);
  left_mps_ = left_mps;
  right_mps_ = right_mps;
}

void IdealDiffDriveModel::advance(double dt_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (stalled_ || dt_s <= 0.0) return;
  const double v = 0.5 * (left_mps_ + right_mps_);
  const double w = (right_mps_ - left_mps_) / separation_m_;
  const double dth = w * dt_s;
  double dx = 0.0, dy = 0.0;
  if (std::fabs(dth) < 1e-9) {
    dx = v * dt_s;
  } else {
    const double r = v / w;
    dx = r * std::sin(dth);
    dy = r * (1.0 - std::cos(dth));
  }
  pose_ = pose_.compose(core::Pose2{dx, dy, dth});
}

core::Pose2 IdealDiffDriveModel::pose() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pose_;
}

void IdealDiffDriveModel::wheelSpeeds(double* left_mps, double* right_mps) const {
  std::lock_guard<std::mutex> lock(mutex_);
  *left_mps = stalled_ ? 0.0 : left_mps_;
  *right_mps = stalled_ ? 0.0 : right_mps_;
}

bool IdealDiffDriveModel::stalled() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stalled_;
}

void IdealDiffDriveModel::setStalled(bool stalled) {
  std::lock_guard<std::mutex> lock(mutex_);
  stalled_ = stalled;
}

P2osEmulator::P2osEmulator(hal::PtyDevice* device, hal::Clock* clock, P2osMotionModel* model,
                           const P2osEmulatorOptions& options)
    : device_(device),
      clock_(clock),
      model_(model),
      options_(options),
      parser_(rx_buffer_.data(), rx_buffer_.size()),
      baud_(options.initial_baud),
      rng_(options.fault_seed) {
  received_.reserve(kMaxReceivedLog);
}

P2osEmulator::~P2osEmulator() { stop(); }

core::Status P2osEmulator::start() {
  if (running_.load()) return core::Status::ok();
  const core::Status valid = options_.conversion.validate();
  if (!valid.isOk()) return valid;
  if (options_.sip_cycle_us <= 0 || options_.watchdog_us <= 0 || options_.poll_slice_us <= 0) {
    return core::invalidArgument("p2os emulator: sip_cycle_us, watchdog_us, poll_slice_us > 0");
  }
  if (p2os::hostBaudRateToCode(options_.initial_baud) < 0) {
    return core::invalidArgument("p2os emulator: initial_baud must be 9600..115200");
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    last_advance_us_ = clock_->now();
  }
  running_.store(true);
  thread_ = std::thread([this] { run(); });
  return core::Status::ok();
}

void P2osEmulator::stop() {
  running_.store(false);
  if (thread_.joinable()) thread_.join();
}

void P2osEmulator::flipBytes(int packets) {
  std::lock_guard<std::mutex> lock(mutex_);
  flip_packets_ += packets;
}

void P2osEmulator::dropBytes(int packets) {
  std::lock_guard<std::mutex> lock(mutex_);
  drop_packets_ += packets;
}

void P2osEmulator::stall(std::int64_t duration_us) {
  std::lock_guard<std::mutex> lock(mutex_);
  stall_until_us_ = clock_->now() + duration_us;
  ++counters_.stalls;
}

void P2osEmulator::resetToPowerOn() {
  std::lock_guard<std::mutex> lock(mutex_);
  resetLocked();
}

void P2osEmulator::resetLocked() {
  state_ = SyncState::kUnsynced;
  motors_enabled_ = false;
  watchdog_tripped_ = false;
  wheel_mode_ = false;
  vel_mmps_ = rvel_degps_ = left_mmps_ = right_mmps_ = 0.0;
  encoder_mode_ = 0;
  baud_ = options_.initial_baud;
  pending_baud_ = 0;
  T_world_odom_ = model_->pose();
  left_distance_mm_ = right_distance_mm_ = 0.0;
  parser_.reset();
  ++counters_.resets;
  applyWheels();
}

bool P2osEmulator::isOpen() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return state_ == SyncState::kOpen;
}

bool P2osEmulator::motorsEnabled() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return motors_enabled_;
}

bool P2osEmulator::watchdogTripped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return watchdog_tripped_;
}

int P2osEmulator::hostBaud() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return baud_;
}

core::Pose2 P2osEmulator::odometryPose() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return T_world_odom_.between(model_->pose());
}

P2osEmulatorCounters P2osEmulator::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  P2osEmulatorCounters c = counters_;
  c.checksum_errors = parser_.counters().checksum_errors;
  return c;
}

std::vector<ReceivedCommand> P2osEmulator::receivedCommands() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return received_;
}

bool P2osEmulator::lineMatches() const {
  if (!options_.check_line_rate) return true;
  const int slave = device_->slaveBaud();
  return slave == 0 || slave == baud_;
}

void P2osEmulator::applyWheels() {
  double left = 0.0, right = 0.0;
  if (state_ == SyncState::kOpen && motors_enabled_ && !watchdog_tripped_) {
    if (wheel_mode_) {
      left = left_mmps_;
      right = right_mmps_;
    } else {
      // Inverse of the P2OS formula w = (R - L) / 2 * DiffConvFactor.
      const double half_diff = rvel_degps_ * kPi / 180.0 / options_.conversion.diff_conv_factor;
      left = vel_mmps_ - half_diff;
      right = vel_mmps_ + half_diff;
    }
  }
  model_->setWheelSpeeds(left * 1e-3, right * 1e-3);
}

void P2osEmulator::advanceModel(core::TimestampUs now) {
  const double dt_s = core::usToSeconds(now - last_advance_us_);
  last_advance_us_ = now;
  if (dt_s <= 0.0) return;
  model_->advance(dt_s);
  double left = 0.0, right = 0.0;
  model_->wheelSpeeds(&left, &right);
  left_distance_mm_ += left * 1e3 * dt_s;
  right_distance_mm_ += right * 1e3 * dt_s;
}

void P2osEmulator::sendPacket(const std::uint8_t* data, std::size_t size) {
  std::array<std::uint8_t, p2os::kMaxPacketBytes> out{};
  std::copy(data, data + size, out.begin());
  if (flip_packets_ > 0) {
    --flip_packets_;
    std::uniform_int_distribution<std::size_t> pos(0, size - 1);
    std::uniform_int_distribution<int> bit(0, 7);
    out[pos(rng_)] ^= static_cast<std::uint8_t>(1u << bit(rng_));
    ++counters_.bytes_flipped;
  } else if (drop_packets_ > 0 && size > 1) {  // one fault per packet
    --drop_packets_;
    std::uniform_int_distribution<std::size_t> pos(0, size - 1);
    const std::size_t p = pos(rng_);
    std::copy(out.begin() + p + 1, out.begin() + size, out.begin() + p);
    --size;
    ++counters_.bytes_dropped;
  }
  if (!lineMatches()) {
    // The host listens at another rate: it hears noise.
    for (std::size_t i = 0; i < size; ++i) out[i] = static_cast<std::uint8_t>(out[i] ^ 0xA5);
    counters_.line_rate_mismatch_bytes += size;
  }
  const long n = device_->write(out.data(), size);
  if (n < static_cast<long>(size)) ++counters_.write_shortfalls;
}

void P2osEmulator::sendSip() {
  const core::Pose2 odom = T_world_odom_.between(model_->pose());
  const p2os::ConversionOptions& conv = options_.conversion;
  double left = 0.0, right = 0.0;
  model_->wheelSpeeds(&left, &right);
  const double left_mmps = left * 1e3, right_mmps = right * 1e3;
  p2os::Sip sip;
  const bool moving = std::fabs(left_mmps) > 0.5 || std::fabs(right_mmps) > 0.5;
  sip.type = moving ? p2os::kTypeSipMoving : p2os::kTypeSipStopped;
  sip.x_pos =
      static_cast<std::uint16_t>(std::llround(odom.x_m * 1e3 / conv.dist_conv_factor) & 0x7FFF);
  sip.y_pos =
      static_cast<std::uint16_t>(std::llround(odom.y_m * 1e3 / conv.dist_conv_factor) & 0x7FFF);
  sip.th_pos = static_cast<std::int16_t>(std::lround(odom.theta_rad / conv.angle_conv_factor));
  sip.left_vel = static_cast<std::int16_t>(std::lround(left_mmps / conv.vel_conv_factor));
  sip.right_vel = static_cast<std::int16_t>(std::lround(right_mmps / conv.vel_conv_factor));
  sip.battery_dv = static_cast<std::uint8_t>(std::lround(options_.battery_v * 10.0));
  sip.battery_x10 = sip.battery_dv;
  sip.stall_bumpers = model_->stalled() ? 0x0101 : 0;
  sip.flags = motors_enabled_ ? p2os::kFlagMotorsEnabled : 0;
  sip.dig_in = 0xFF;
  sip.dig_out = 0xFF;
  const double w_degps = (right_mmps - left_mmps) * 0.5 * conv.diff_conv_factor * 180.0 / kPi;
  sip.rot_vel = static_cast<std::int16_t>(std::lround(w_degps * 10.0));
  std::array<std::uint8_t, p2os::kMaxPacketBytes> packet{};
  std::size_t n = 0;
  if (p2os::buildSip(sip, packet.data(), packet.size(), &n) == p2os::CodecStatus::kOk) {
    sendPacket(packet.data(), n);
    ++counters_.sips_sent;
  }
  if (encoder_mode_ > 0) {
    p2os::EncoderPac encoder;
    encoder.left =
        static_cast<std::int32_t>(std::llround(left_distance_mm_ * options_.ticks_per_mm));
    encoder.right =
        static_cast<std::int32_t>(std::llround(right_distance_mm_ * options_.ticks_per_mm));
    if (p2os::buildEncoderPac(encoder, packet.data(), packet.size(), &n) ==
        p2os::CodecStatus::kOk) {
      sendPacket(packet.data(), n);
      ++counters_.encoder_packets_sent;
    }
    if (encoder_mode_ == 1) encoder_mode_ = 0;
  }
  if (pending_baud_ != 0) {
    // HOSTBAUD takes effect after the current SIP (spec §B12).
    baud_ = pending_baud_;
    pending_baud_ = 0;
    ++counters_.baud_changes;
  }
}

void P2osEmulator::handlePacket(const p2os::PacketView& packet, core::TimestampUs now) {
  p2os::CommandView cmd;
  if (p2os::decodeCommand(packet.data, packet.size, &cmd) != p2os::CodecStatus::kOk) {
    ++counters_.ignored_commands;
    return;
  }
  ++counters_.packets_received;
  if (received_.size() < kMaxReceivedLog) {
    received_.push_back(
        ReceivedCommand{now, cmd.command, cmd.has_int, cmd.int_value, state_ == SyncState::kOpen});
  }
  std::array<std::uint8_t, p2os::kMaxPacketBytes> out{};
  std::size_t n = 0;
  if (state_ != SyncState::kOpen) {
    switch (cmd.command) {
      case p2os::kSync0:
        if (p2os::encodeCommand(p2os::kSync0, out.data(), out.size(), &n) ==
            p2os::CodecStatus::kOk) {
          sendPacket(out.data(), n);
        }
        state_ = SyncState::kGotSync0;
        ++counters_.syncs_answered;
        return;
      case p2os::kSync1:
        if (state_ == SyncState::kSynced) {
          // OPEN: start the servers and the SIP stream; motors start disabled.
          state_ = SyncState::kOpen;
          motors_enabled_ = false;
          watchdog_tripped_ = false;
          wheel_mode_ = false;
          vel_mmps_ = rvel_degps_ = left_mmps_ = right_mmps_ = 0.0;
          last_packet_us_ = now;
          next_sip_us_ = now + options_.sip_cycle_us;
          ++counters_.sessions_opened;
          applyWheels();
          return;
        }
        // Out-of-sequence SYNC1: follow the client's number (AMRISim default).
        if (p2os::encodeCommand(p2os::kSync1, out.data(), out.size(), &n) ==
            p2os::CodecStatus::kOk) {
          sendPacket(out.data(), n);
        }
        state_ = SyncState::kGotSync1;
        ++counters_.syncs_answered;
        return;
      case p2os::kSync2: {
        p2os::RobotIdentity id;
        id.name.assign(options_.name);
        id.robot_class.assign(options_.robot_class);
        id.subclass.assign(options_.subclass);
        if (p2os::buildSync2Reply(id, out.data(), out.size(), &n) == p2os::CodecStatus::kOk) {
          sendPacket(out.data(), n);
        }
        state_ = SyncState::kSynced;
        ++counters_.syncs_answered;
        return;
      }
      default:
        ++counters_.ignored_commands;  // not connected: ignore everything but SYNCs
        return;
    }
  }

  // Open session: every packet feeds the watchdog.
  last_packet_us_ = now;
  if (watchdog_tripped_) {
    watchdog_tripped_ = false;  // resume the last command (MAN-PB)
    applyWheels();
  }
  const int value = cmd.has_int ? cmd.int_value : 0;
  switch (cmd.command) {
    case p2os::kPulse:
    case p2os::kOpen:
      break;
    case p2os::kClose:
      state_ = SyncState::kUnsynced;
      motors_enabled_ = false;
      vel_mmps_ = rvel_degps_ = left_mmps_ = right_mmps_ = 0.0;
      ++counters_.sessions_closed;
      break;
    case p2os::kEnable:
      motors_enabled_ = value != 0;
      if (!motors_enabled_) vel_mmps_ = rvel_degps_ = left_mmps_ = right_mmps_ = 0.0;
      break;
    case p2os::kSetO:
      T_world_odom_ = model_->pose();
      break;
    case p2os::kVel:
    case p2os::kRVel:
    case p2os::kVel2:
      if (!motors_enabled_) {
        ++counters_.ignored_commands;  // no effect until ENABLE 1
        break;
      }
      if (cmd.command == p2os::kVel2) {
        int left = 0, right = 0;
        p2os::decodeVel2(value, &left, &right);
        wheel_mode_ = true;
        left_mmps_ = left * options_.conversion.vel2_divisor;
        right_mmps_ = right * options_.conversion.vel2_divisor;
      } else {
        if (wheel_mode_) vel_mmps_ = rvel_degps_ = 0.0;
        wheel_mode_ = false;
        (cmd.command == p2os::kVel ? vel_mmps_ : rvel_degps_) = value;
      }
      break;
    case p2os::kStop:
    case p2os::kEStop:
      wheel_mode_ = false;
      vel_mmps_ = rvel_degps_ = left_mmps_ = right_mmps_ = 0.0;
      break;
    case p2os::kConfig: {
      p2os::ConfigPac c;
      c.robot_type.assign(options_.robot_class);
      c.subtype.assign(options_.subclass);
      c.serial_number.assign("SIM");
      c.rot_vel_top = 300;
      c.trans_vel_top = 2200;
      c.rot_acc_top = 300;
      c.trans_acc_top = 1000;
      c.pwm_max = 1000;
      c.name.assign(options_.name);
      c.sip_cycle_ms =
          static_cast<std::uint8_t>(std::clamp<std::int64_t>(options_.sip_cycle_us / 1000, 1, 255));
      c.host_baud = static_cast<std::uint8_t>(p2os::hostBaudRateToCode(baud_));
      c.low_battery = 110;
      c.rev_count = 16570;
      c.watchdog_ms = static_cast<std::uint16_t>(
          std::clamp<std::int64_t>(options_.watchdog_us / 1000, 1, 65535));
      c.reset_baud = options_.supports_hostbaud ? 2 : 0;
      c.ticks_mm = static_cast<std::uint16_t>(options_.ticks_per_mm);
      c.firmware_version.assign("S.0");
      if (p2os::buildConfigPac(c, out.data(), out.size(), &n) == p2os::CodecStatus::kOk) {
        sendPacket(out.data(), n);
        ++counters_.configs_sent;
      }
      break;
    }
    case p2os::kEncoder:
      encoder_mode_ = value;
      break;
    case p2os::kHostBaud: {
      const int rate = p2os::hostBaudCodeToRate(value);
      if (rate > 0 && options_.supports_hostbaud) {
        pending_baud_ = rate;
      } else {
        ++counters_.ignored_commands;
      }
      break;
    }
    case p2os::kReset:
      resetLocked();
      return;
    default:
      break;  // accepted, no effect in this emulator
  }
  applyWheels();
}

void P2osEmulator::run() {
  while (running_.load()) {
    std::int64_t timeout_us = options_.poll_slice_us;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (state_ == SyncState::kOpen) {
        timeout_us = std::clamp<std::int64_t>(next_sip_us_ - clock_->now(), 0, timeout_us);
      }
    }
    std::array<std::uint8_t, 512> input{};
    const long got = device_->read(input.data(), input.size(), timeout_us);

    std::lock_guard<std::mutex> lock(mutex_);
    const core::TimestampUs now = clock_->now();
    advanceModel(now);
    const bool stalled = now < stall_until_us_;
    if (got > 0 && !stalled) {
      if (!lineMatches()) {
        counters_.line_rate_mismatch_bytes += static_cast<std::uint64_t>(got);
      } else {
        std::size_t offset = 0;
        while (offset < static_cast<std::size_t>(got)) {
          offset += parser_.append(input.data() + offset, static_cast<std::size_t>(got) - offset);
          p2os::PacketView packet;
          while (parser_.next(&packet)) handlePacket(packet, now);
        }
      }
    }
    if (state_ != SyncState::kOpen) continue;
    if (!watchdog_tripped_ && now - last_packet_us_ > options_.watchdog_us) {
      watchdog_tripped_ = true;  // drives stop; the set-points are kept
      ++counters_.watchdog_expiries;
      applyWheels();
    }
    if (now >= next_sip_us_) {
      if (!stalled) sendSip();
      next_sip_us_ += options_.sip_cycle_us;
      if (next_sip_us_ <= now) next_sip_us_ = now + options_.sip_cycle_us;
    }
  }
}

}  // namespace deltamap::sim
