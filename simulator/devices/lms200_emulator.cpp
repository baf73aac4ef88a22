#include "simulator/devices/lms200_emulator.h"

#include <poll.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace deltamap::sim {

namespace lms = hal::lms200;

Lms200RangeSource::~Lms200RangeSource() = default;

RoomRangeSource::RoomRangeSource(double front_m, double back_m, double left_m, double right_m,
                                 double pillar_x_m, double pillar_y_m, double pillar_radius_m)
    : front_m_(front_m),
      back_m_(back_m),
      left_m_(left_m),
      right_m_(right_m),
      pillar_x_m_(pillar_x_m),
      pillar_y_m_(pillar_y_m),
      pillar_radius_m_(pillar_radius_m) {}

void RoomRangeSource::ranges(core::TimestampUs /*t*/, double angle_min_rad,
                             double angle_increment_rad, int count, float* ranges_m) {
  for (int i = 0; i < count; ++i) {
    const double a = angle_min_rad + i * angle_increment_rad;
    const double dx = std::cos(a);
    const double dy = std::sin(a);
    double best = INFINITY;
    if (dx > 1e-9) best = std::min(best, front_m_ / dx);
    if (dx < -1e-9) best = std::min(best, -back_m_ / dx);
    if (dy > 1e-9) best = std::min(best, left_m_ / dy);
    if (dy < -1e-9) best = std::min(best, -right_m_ / dy);
    if (pillar_radius_m_ > 0.0) {
      // Ray-circle intersection: |s*d - c|^2 = r^2.
      const double b = dx * pillar_x_m_ + dy * pillar_y_m_;
      const double c = pillar_x_m_ * pillar_x_m_ + pillar_y_m_ * pillar_y_m_ -
                       pillar_radius_m_ * pillar_radius_m_;
      const double disc = b * b - c;
      if (disc >= 0.0) {
        const double s = b - std::sqrt(disc);
        if (s > 0.0) best = std::min(best, s);
      }
    }
    ranges_m[i] = static_cast<float>(best);
  }
}

core::Status Lms200EmulatorOptions::validate() const {
  if (power_on_delay_us < 0 || configure_delay_us < 0 || tx_lookahead_us < 0) {
    return core::invalidArgument("lms200 emulator: delays must not be negative");
  }
  if (!(sweep_hz > 0.0 && sweep_hz <= 1000.0)) {
    return core::invalidArgument("lms200 emulator: sweep_hz must be in (0, 1000]");
  }
  if (lms::baudModeCode(permanent_baud) == 0) {
    return core::invalidArgument("lms200 emulator: permanent_baud must be 9600/19200/38400/500000");
  }
  if (lms_address > lms::kMaxLmsAddress) {
    return core::invalidArgument("lms200 emulator: lms_address must be 0..4");
  }
  if (!lms::isValidVariant(angle_deg, resolution_cdeg)) {
    return core::invalidArgument("lms200 emulator: invalid variant");
  }
  return core::Status::ok();
}

core::Result<std::unique_ptr<Lms200Emulator>> Lms200Emulator::create(
    hal::Clock* clock, Lms200RangeSource* source, const Lms200EmulatorOptions& options) {
  core::Status status = options.validate();
  if (!status.isOk()) return status;
  if (clock == nullptr || source == nullptr) {
    return core::invalidArgument("lms200 emulator: clock and source are required");
  }
  auto pty = hal::PtyDevice::create();
  if (!pty.isOk()) return pty.status();
  return std::unique_ptr<Lms200Emulator>(
      new Lms200Emulator(clock, source, options, std::move(pty).value()));
}

Lms200Emulator::Lms200Emulator(hal::Clock* clock, Lms200RangeSource* source,
                               const Lms200EmulatorOptions& options,
                               std::unique_ptr<hal::PtyDevice> pty)
    : clock_(clock),
      source_(source),
      options_(options),
      pty_(std::move(pty)),
      config_(options.config),
      local_config_(options.config),
      parser_(rx_buffer_, sizeof(rx_buffer_), lms::Direction::kToDevice),
      rng_(options.seed) {
  permanent_baud_ = options.permanent_baud;
}

Lms200Emulator::~Lms200Emulator() { stop(); }

void Lms200Emulator::start() {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this] { run(); });
}

void Lms200Emulator::stop() {
  running_.store(false);
  if (thread_.joinable()) thread_.join();
}

void Lms200Emulator::setFaults(const Lms200Faults& faults) {
  std::lock_guard<std::mutex> lock(control_mutex_);
  faults_ = faults;
}

void Lms200Emulator::stallFor(std::int64_t duration_us) {
  std::lock_guard<std::mutex> lock(control_mutex_);
  stall_request_us_ = std::max<std::int64_t>(duration_us, 1);
}

void Lms200Emulator::triggerReset() {
  std::lock_guard<std::mutex> lock(control_mutex_);
  reset_request_ = true;
}

Lms200EmulatorStats Lms200Emulator::stats() const {
  std::lock_guard<std::mutex> lock(control_mutex_);
  return stats_;
}

lms::ConfigBlock Lms200Emulator::config() const {
  std::lock_guard<std::mutex> lock(control_mutex_);
  return config_;
}

int Lms200Emulator::hostBaud() const {
  const int baud = pty_->slaveBaud();
  return baud > 0 ? baud : device_baud_.load();
}

core::TimestampUs Lms200Emulator::scanPeriodUs() const {
  const int interlace = resolution_cdeg_ == 25 ? 4 : resolution_cdeg_ == 50 ? 2 : 1;
  return static_cast<core::TimestampUs>(std::llround(interlace * 1e6 / options_.sweep_hz));
}

bool Lms200Emulator::lineIdle(core::TimestampUs now_us) const {
  // Empty queue and the last byte has left at the line rate (not just been written ahead).
  return tx_size_ == 0 && tx_next_byte_us_ <= static_cast<double>(now_us);
}

void Lms200Emulator::powerOn(core::TimestampUs now_us) {
  tx_head_ = 0;
  tx_size_ = 0;
  parser_.reset();
  device_baud_.store(permanent_baud_);
  mode_.store(lms::kModeOnRequest);
  installation_ = false;
  pending_baud_ = 0;
  pending_reset_ = false;
  deferred_size_ = 0;
  angle_deg_ = options_.angle_deg;
  resolution_cdeg_ = options_.resolution_cdeg;
  powered_ = false;
  ready_at_us_ = now_us + options_.power_on_delay_us;
}

void Lms200Emulator::run() {
  powerOn(clock_->now());
  tx_next_byte_us_ = static_cast<double>(clock_->now());
  while (running_.load()) {
    const core::TimestampUs now = clock_->now();
    bool reset = false;
    {
      std::lock_guard<std::mutex> lock(control_mutex_);
      faults_copy_ = faults_;
      reset = reset_request_;
      reset_request_ = false;
      if (stall_request_us_ > 0) {
        silent_until_us_ = std::max(silent_until_us_, now + stall_request_us_);
        stall_request_us_ = 0;
        local_stats_.stalls += 1;
      }
    }
    if (reset) {
      local_stats_.resets += 1;
      powerOn(now);
    }
    if (!powered_ && now >= ready_at_us_) {
      powered_ = true;
      if (options_.send_power_on_telegram) {
        static const char kPowerOn[] = "LMS200;30106;V02.30 ;";  // 21 bytes: 29 on the wire
        queueReply(lms::kReplyPowerOn, reinterpret_cast<const std::uint8_t*>(kPowerOn), 21, false);
      }
    }
    handleInput(now);
    if (deferred_size_ > 0 && now >= deferred_at_us_) {
      queueTelegram(deferred_, deferred_size_, false);
      deferred_size_ = 0;
    }
    if (powered_ && mode_.load() == lms::kModeContinuous) {
      if (now >= next_scan_us_) {
        // One completed scan per period; the line takes it only when idle (spec §A12).
        std::uint64_t missed = 0;
        while (next_scan_us_ + scanPeriodUs() <= now) {
          next_scan_us_ += scanPeriodUs();
          ++missed;
        }
        next_scan_us_ += scanPeriodUs();
        local_stats_.scans_dropped += missed;
        if (lineIdle(now) && now >= silent_until_us_) {
          queueScan(now, false);
        } else {
          local_stats_.scans_dropped += 1;
        }
      }
    }
    pumpOutput(now);
    if (lineIdle(clock_->now())) {
      if (pending_baud_ != 0) {
        device_baud_.store(pending_baud_);
        pending_baud_ = 0;
        local_stats_.baud_changes += 1;
      }
      if (pending_reset_) {
        local_stats_.resets += 1;
        powerOn(now);
      }
    }
    {
      std::lock_guard<std::mutex> lock(control_mutex_);
      stats_ = local_stats_;
      config_ = local_config_;
    }
    // Sleep until input arrives or the next byte / scan is due (at most 1 ms).
    pollfd pfd{pty_->masterFd(), POLLIN, 0};
    const int timeout_ms = tx_size_ > 0 ? 0 : 1;
    if (tx_size_ > 0) {
      const core::TimestampUs wake = static_cast<core::TimestampUs>(tx_next_byte_us_);
      clock_->sleepUntil(std::min(wake, clock_->now() + 1000));
    } else {
      ::poll(&pfd, 1, timeout_ms);
    }
  }
}

void Lms200Emulator::handleInput(core::TimestampUs now_us) {
  std::uint8_t chunk[512];
  for (;;) {
    const long n = pty_->read(chunk, sizeof(chunk), 0);
    if (n <= 0) return;
    if (!powered_ || now_us < silent_until_us_) continue;  // deaf: powering up or stalled
    if (hostBaud() != device_baud_.load()) {
      local_stats_.mismatched_bytes += static_cast<std::uint64_t>(n);
      continue;
    }
    std::size_t off = 0;
    while (off < static_cast<std::size_t>(n)) {
      off += parser_.feed(chunk + off, static_cast<std::size_t>(n) - off, now_us);
      for (auto e = parser_.next(); e != lms::StreamParser::Event::kNone; e = parser_.next()) {
        if (e == lms::StreamParser::Event::kTelegram) handleRequest(parser_.telegram(), now_us);
      }
      if (parser_.counters().crc_errors != seen_crc_errors_) {
        seen_crc_errors_ = parser_.counters().crc_errors;
        const std::uint8_t nak = lms::kNak;
        queueBytes(&nak, 1);
        local_stats_.naks += 1;
      }
    }
  }
}

void Lms200Emulator::handleRequest(const lms::Telegram& request, core::TimestampUs now_us) {
  local_stats_.requests += 1;
  const std::uint8_t* d = request.data;
  const std::size_t n = request.data_size;
  switch (request.command) {
    case lms::kCmdSwitchMode: {
      if (n < 1) break;
      std::uint8_t result = 0x00;
      const std::uint8_t mode = d[0];
      if (mode == lms::kModeInstallation) {
        if (n == 9 && std::memcmp(d + 1, "SICK_LMS", 8) == 0) {
          installation_ = true;
          mode_.store(lms::kModeInstallation);
        } else {
          result = 0x01;  // wrong password
        }
      } else if (mode == lms::kModeContinuous || mode == lms::kModeOnRequest) {
        installation_ = false;
        mode_.store(mode);
        next_scan_us_ = now_us + scanPeriodUs();
      } else if (lms::baudFromModeCode(mode) != 0 && n == 1) {
        pending_baud_ = lms::baudFromModeCode(mode);  // after this reply, at the old rate
      } else {
        result = 0x01;  // not emulated
      }
      queueReply(lms::kReplySwitchMode, &result, 1, true);
      return;
    }
    case lms::kCmdRequestValues:
      if (n == 1 && d[0] == 0x01) {
        queueScan(now_us, true);
        return;
      }
      break;
    case lms::kCmdRequestStatus: {
      lms::StatusBlock status;
      std::memcpy(status.software_version.data(), "V02.30 ", 7);
      status.operating_mode = mode_.load();
      status.measuring_mode = local_config_.measuringMode();
      status.angle_deg = angle_deg_;
      status.resolution_cdeg = resolution_cdeg_;
      status.baud_code = lms::baudModeCode(device_baud_.load());
      status.permanent_baud = permanent_baud_ == device_baud_.load() ? 1 : 0;
      status.lms_address = options_.lms_address;
      status.unit = local_config_.unit();
      status.laser_on = true;
      std::uint8_t data[lms::kStatusDataBytes];
      lms::encodeStatusData(status, data);
      queueReply(lms::kReplyStatus, data, sizeof(data), true);
      return;
    }
    case lms::kCmdRequestErrors:
      queueReply(lms::kReplyErrors, nullptr, 0, true);
      return;
    case lms::kCmdRequestType: {
      static const char kType[] = "LMS200;30106";
      queueReply(lms::kReplyType, reinterpret_cast<const std::uint8_t*>(kType), sizeof(kType) - 1,
                 true);
      return;
    }
    case lms::kCmdSwitchVariant: {
      if (n != 4) break;
      const int angle = d[0] | (d[1] << 8);
      const int resolution = d[2] | (d[3] << 8);
      std::uint8_t reply[5] = {0x00};
      if (lms::isValidVariant(angle, resolution)) {
        reply[0] = 0x01;
        angle_deg_ = angle;
        resolution_cdeg_ = resolution;
        // The LMS stops sending when the variant changes mid-stream (sicktoolbox).
        if (mode_.load() == lms::kModeContinuous) mode_.store(lms::kModeOnRequest);
      }
      reply[1] = static_cast<std::uint8_t>(angle_deg_ & 0xFF);
      reply[2] = static_cast<std::uint8_t>(angle_deg_ >> 8);
      reply[3] = static_cast<std::uint8_t>(resolution_cdeg_ & 0xFF);
      reply[4] = static_cast<std::uint8_t>(resolution_cdeg_ >> 8);
      queueReply(lms::kReplyVariant, reply, sizeof(reply), true);
      return;
    }
    case lms::kCmdPermanentBaud: {
      std::uint8_t result = 0x00;
      if (installation_ && n == 1 && d[0] == 0x01) {
        permanent_baud_ = device_baud_.load();
        result = 0x01;
      }
      queueReply(static_cast<std::uint8_t>(lms::kCmdPermanentBaud + 0x80), &result, 1, true);
      return;
    }
    case lms::kCmdRequestConfig:
      queueReply(lms::kReplyConfig, local_config_.bytes.data(), lms::kConfigBlockBytes, true);
      return;
    case lms::kCmdConfigure: {
      std::uint8_t reply[1 + lms::kConfigBlockBytes] = {0x00};
      if (installation_ && n >= lms::kMinConfigBlockBytes && n <= lms::kConfigBlockBytes) {
        std::memcpy(local_config_.bytes.data(), d, n);
        reply[0] = 0x01;
        local_stats_.config_writes += 1;
      }
      std::memcpy(reply + 1, local_config_.bytes.data(), lms::kConfigBlockBytes);
      const std::uint8_t ack = lms::kAck;
      queueBytes(&ack, 1);
      deferred_size_ =
          lms::buildReply(lms::kReplyConfigure, reply, sizeof(reply), lms::kDefaultStatusByte,
                          deferred_, sizeof(deferred_), options_.lms_address);
      deferred_at_us_ = now_us + options_.configure_delay_us;
      return;
    }
    case lms::kCmdReset:
      queueReply(lms::kReplyResetConfirm, nullptr, 0, true);
      pending_reset_ = true;  // after the 0x91 went out
      return;
    default:
      break;
  }
  queueReply(lms::kReplyIncorrectCommand, nullptr, 0, true);
}

void Lms200Emulator::queueBytes(const std::uint8_t* data, std::size_t size) {
  if (tx_head_ > 0) {
    std::memmove(tx_, tx_ + tx_head_, tx_size_);
    tx_head_ = 0;
  }
  if (tx_size_ + size > kTxCapacity) return;  // line hopelessly behind: lose it
  if (tx_size_ == 0) {
    tx_next_byte_us_ = std::max(tx_next_byte_us_, static_cast<double>(clock_->now()));
  }
  std::memcpy(tx_ + tx_size_, data, size);
  tx_size_ += size;
}

void Lms200Emulator::queueTelegram(const std::uint8_t* data, std::size_t size, bool with_ack) {
  if (with_ack) {
    const std::uint8_t ack = lms::kAck;
    queueBytes(&ack, 1);
  }
  std::uint8_t frame[lms::kMaxTelegramBytes];
  std::size_t n = std::min(size, sizeof(frame));
  std::memcpy(frame, data, n);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  if (faults_copy_.stall_probability > 0.0 && uniform(rng_) < faults_copy_.stall_probability) {
    silent_until_us_ = clock_->now() + faults_copy_.stall_us;
    local_stats_.stalls += 1;
  }
  if (faults_copy_.flip_probability > 0.0 && uniform(rng_) < faults_copy_.flip_probability) {
    frame[rng_() % n] ^= static_cast<std::uint8_t>(1u << (rng_() % 8));
    local_stats_.flips += 1;
  }
  if (faults_copy_.drop_probability > 0.0 && n > 1 &&
      uniform(rng_) < faults_copy_.drop_probability) {
    const std::size_t pos = rng_() % n;
    std::memmove(frame + pos, frame + pos + 1, n - pos - 1);
    n -= 1;
    local_stats_.drops += 1;
  }
  queueBytes(frame, n);
}

void Lms200Emulator::queueReply(std::uint8_t code, const std::uint8_t* data, std::size_t size,
                                bool with_ack) {
  std::uint8_t frame[lms::kMaxTelegramBytes];
  const std::size_t n = lms::buildReply(code, data, size, lms::kDefaultStatusByte, frame,
                                        sizeof(frame), options_.lms_address);
  if (n > 0) queueTelegram(frame, n, with_ack);
}

void Lms200Emulator::queueScan(core::TimestampUs now_us, bool with_ack) {
  constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
  const int count = lms::valueCount(angle_deg_, resolution_cdeg_);
  const double increment_rad = resolution_cdeg_ * 0.01 * kDegToRad;
  const double angle_min_rad = -0.5 * angle_deg_ * kDegToRad;  // first value at the right end
  source_->ranges(now_us - scanPeriodUs() / 2, angle_min_rad, increment_rad, count, ranges_m_);
  lms::Unit unit = local_config_.unit();
  if (static_cast<int>(unit) > 2) unit = lms::Unit::kCm;
  for (int i = 0; i < count; ++i) values_[i] = lms::encodeRangeValue(ranges_m_[i], unit);
  std::uint8_t frame[lms::kMaxTelegramBytes];
  const std::size_t n =
      lms::buildMeasuredValues(values_, count, unit, false, 0, lms::kDefaultStatusByte, frame,
                               sizeof(frame), options_.lms_address);
  local_stats_.scans_sent += 1;
  queueTelegram(frame, n, with_ack);
}

void Lms200Emulator::pumpOutput(core::TimestampUs now_us) {
  if (tx_size_ == 0) {
    tx_next_byte_us_ = std::max(tx_next_byte_us_, static_cast<double>(now_us));
    return;
  }
  if (now_us < silent_until_us_) {
    tx_next_byte_us_ = static_cast<double>(silent_until_us_);
    return;
  }
  const double byte_us = 10e6 / device_baud_.load();
  std::size_t count = 0;
  const double horizon_us = static_cast<double>(now_us + options_.tx_lookahead_us);
  while (count < tx_size_ && tx_next_byte_us_ <= horizon_us) {
    ++count;
    tx_next_byte_us_ += byte_us;
  }
  if (count == 0) return;
  std::uint8_t out[kTxCapacity];
  std::memcpy(out, tx_ + tx_head_, count);
  if (hostBaud() != device_baud_.load()) {
    // A receiver at another rate sees framing garbage, not our bytes.
    for (std::size_t i = 0; i < count; ++i) out[i] = static_cast<std::uint8_t>(rng_());
    local_stats_.garbled_bytes += count;
  }
  const long written = pty_->write(out, count);  // a line with no listener just loses bytes
  local_stats_.bytes_sent += count;
  if (written < static_cast<long>(count)) {
    local_stats_.bytes_lost += count - static_cast<std::size_t>(std::max(written, 0L));
  }
  tx_head_ += count;
  tx_size_ -= count;
}

}  // namespace deltamap::sim
