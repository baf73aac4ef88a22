#include "hal/lms200/lms200_driver.h"

#include <algorithm>
#include <chrono>
#include <cstring>

namespace deltamap::hal {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

core::Status unavailable(std::string message) {
  return core::Status(core::StatusCode::kUnavailable, std::move(message));
}

std::string hexByte(std::uint8_t b) {
  static const char kDigits[] = "0123456789ABCDEF";
  return std::string("0x") + kDigits[b >> 4] + kDigits[b & 0x0F];
}

}  // namespace

core::Status Lms200Options::validate() const {
  if (lms200::baudModeCode(baud) == 0) {
    return core::invalidArgument("lms200: baud must be 9600, 19200, 38400 or 500000, not " +
                                 std::to_string(baud));
  }
  if (!lms200::isValidVariant(angle_deg, resolution_cdeg)) {
    return core::invalidArgument("lms200: variant " + std::to_string(angle_deg) + " deg / " +
                                 std::to_string(resolution_cdeg) +
                                 " cdeg is not one of 180/100, 180/50, 100/100, 100/50, 100/25");
  }
  if (unit != lms200::Unit::kMm && unit != lms200::Unit::kCm) {
    return core::invalidArgument("lms200: unit must be mm or cm");
  }
  if (lms_address > lms200::kMaxLmsAddress) {
    return core::invalidArgument("lms200: lms_address must be 0..4");
  }
  if (password.size() != 8) return core::invalidArgument("lms200: password must be 8 characters");
  if (tries < 1 || tries > 10) return core::invalidArgument("lms200: tries must be 1..10");
  if (reply_timeout_us <= 0 || mode_timeout_us <= 0 || config_timeout_us <= 0 ||
      startup_timeout_us <= 0 || baud_settle_us < 0 || stream_timeout_us < 0) {
    return core::invalidArgument("lms200: timeouts must be positive");
  }
  if (reinit_backoff_min_us <= 0 || reinit_backoff_max_us < reinit_backoff_min_us) {
    return core::invalidArgument("lms200: need 0 < reinit_backoff_min_us <= reinit_backoff_max_us");
  }
  if (!(sweep_hz > 0.0)) return core::invalidArgument("lms200: sweep_hz must be positive");
  if (!(range_min_m >= 0.0 && range_max_m > range_min_m)) {
    return core::invalidArgument("lms200: need 0 <= range_min_m < range_max_m");
  }
  for (int b : probe_bauds) {
    if (lms200::baudModeCode(b) == 0) {
      return core::invalidArgument("lms200: probe baud " + std::to_string(b) + " unsupported");
    }
  }
  return core::Status::ok();
}

void measuredValuesToScan(const lms200::MeasuredValues& values, const Lms200Options& options,
                          core::TimestampUs stamp_us, core::Scan* scan) {
  scan->stamp_us = stamp_us;
  scan->angle_min_rad = -0.5 * options.angle_deg * kDegToRad;
  scan->angle_increment_rad = options.resolution_cdeg * 0.01 * kDegToRad;
  scan->range_min_m = options.range_min_m;
  scan->range_max_m = std::min(options.range_max_m, lms200::encodingLimitMetres(values.unit));
  const int count = std::min(values.count, core::kMaxBeams);
  scan->beam_count = count;
  std::memcpy(scan->ranges_m.data(), values.range_m.data(), sizeof(float) * count);
  std::memcpy(scan->flags.data(), values.flags.data(), count);
}

core::Result<std::unique_ptr<Lms200Driver>> Lms200Driver::create(SerialPort* port, Clock* clock,
                                                                 const Lms200Options& options) {
  core::Status status = options.validate();
  if (!status.isOk()) return status;
  if (port == nullptr || clock == nullptr) {
    return core::invalidArgument("lms200: port and clock are required");
  }
  return std::unique_ptr<Lms200Driver>(new Lms200Driver(port, clock, options));
}

Lms200Driver::Lms200Driver(SerialPort* port, Clock* clock, const Lms200Options& options)
    : port_(port),
      clock_(clock),
      options_(options),
      parser_(rx_buffer_, sizeof(rx_buffer_), lms200::Direction::kFromDevice) {}

Lms200Driver::~Lms200Driver() { stop(); }

std::int64_t Lms200Driver::streamTimeoutUs() const {
  int baud = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    baud = stats_.baud;
  }
  return streamTimeoutForBaud(baud > 0 ? baud : options_.baud);
}

std::int64_t Lms200Driver::streamTimeoutForBaud(int baud) const {
  if (options_.stream_timeout_us > 0) return options_.stream_timeout_us;
  const double bytes = 1 + lms200::kHeaderBytes + 4 + 2.0 * options_.beamCount() + 2;
  const double line_us = bytes * 10e6 / baud;
  const double period_us = options_.interlace() * 1e6 / options_.sweep_hz;
  return static_cast<std::int64_t>(3.0 * std::max(line_us, period_us)) + 200000;
}

void Lms200Driver::sleepFor(std::int64_t duration_us) {
  const core::TimestampUs until = clock_->now() + duration_us;
  while (!stop_requested_.load()) {
    const core::TimestampUs now = clock_->now();
    if (now >= until) return;
    clock_->sleepUntil(std::min(until, now + 50000));
  }
}

void Lms200Driver::syncParserStats() {
  const auto& c = parser_.counters();
  std::lock_guard<std::mutex> lock(mutex_);
  stats_.crc_errors = c.crc_errors;
  stats_.garbage_bytes = c.garbage_bytes;
  stats_.length_errors = c.length_errors;
  stats_.interbyte_timeouts = c.timeouts;
  stats_.naks = c.naks;
  stats_.baud = port_->baud();
}

std::uint64_t Lms200Driver::damagedTelegrams() const {
  return parser_.counters().crc_errors + parser_.counters().timeouts;
}

core::Status Lms200Driver::transact(const std::uint8_t* request, std::size_t size,
                                    std::uint8_t expected_reply, std::int64_t timeout_us,
                                    int tries) {
  core::Status last =
      core::Status(core::StatusCode::kTimeout,
                   "no reply " + hexByte(expected_reply) + " to command " + hexByte(request[4]));
  for (int attempt = 0; attempt < tries && !stop_requested_.load(); ++attempt) {
    port_->flush();
    parser_.reset();
    core::Status written = port_->write(request, size);
    if (!written.isOk()) {
      if (written.code() == core::StatusCode::kUnavailable) return written;
      last = written;
      continue;
    }
    const core::TimestampUs deadline = clock_->now() + timeout_us;
    bool retry = false;
    // A NAK, or a corrupted / truncated telegram, while waiting is most likely the answer to
    // our request: ask again as soon as the line goes quiet instead of waiting for the
    // timeout. While a stream is still in flight the line never goes quiet, and stray 0x15
    // bytes or damaged scans there must not count (GearBox ignores them).
    bool nak_pending = false;  // a 0x15 ended the last chunk
    const std::uint64_t damaged_at_start = damagedTelegrams();
    while (!retry && !stop_requested_.load()) {
      const core::TimestampUs now = clock_->now();
      if (now >= deadline) break;
      const long n =
          port_->read(chunk_, sizeof(chunk_), std::min<std::int64_t>(deadline - now, 50000));
      if (n < 0) {
        std::lock_guard<std::mutex> lock(mutex_);
        stats_.device_gone += 1;
        return unavailable("lms200: device vanished");
      }
      const core::TimestampUs t = clock_->now();
      if (n == 0) {
        parser_.expire(t);
        if (nak_pending) {
          last = core::dataLoss("lms200: NAK for command " + hexByte(request[4]));
          retry = true;
        } else if (damagedTelegrams() != damaged_at_start) {
          last = core::dataLoss("lms200: damaged reply to command " + hexByte(request[4]));
          retry = true;
        }
        continue;
      }
      bool saw_nak = false;
      std::size_t off = 0;
      while (off < static_cast<std::size_t>(n) && !retry) {
        off += parser_.feed(chunk_ + off, static_cast<std::size_t>(n) - off, t);
        for (auto e = parser_.next(); e != lms200::StreamParser::Event::kNone && !retry;
             e = parser_.next()) {
          if (e == lms200::StreamParser::Event::kNak) {
            saw_nak = true;
          } else if (e == lms200::StreamParser::Event::kTelegram) {
            const lms200::Telegram& tg = parser_.telegram();
            if (tg.command == expected_reply) {
              std::memcpy(reply_copy_, tg.data - 5, tg.frame_size);
              lms200::parseTelegram(reply_copy_, tg.frame_size, lms200::Direction::kFromDevice,
                                    &reply_);
              syncParserStats();
              return core::Status::ok();
            }
            if (tg.command == lms200::kReplyIncorrectCommand) {
              last = core::invalidArgument("lms200: incorrect command " + hexByte(request[4]));
              retry = true;
            } else if (tg.command == lms200::kReplyPowerOn) {
              std::lock_guard<std::mutex> lock(mutex_);
              stats_.power_on_telegrams += 1;
              retry = true;  // it just rebooted and lost the request
            }
          }
        }
      }
      nak_pending = saw_nak && chunk_[n - 1] == lms200::kNak && parser_.pendingBytes() == 0;
    }
    if (!retry) {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.request_timeouts += 1;
    }
  }
  syncParserStats();
  return last;
}

core::Status Lms200Driver::simpleMode(std::uint8_t mode, std::int64_t timeout_us, int tries) {
  std::uint8_t request[16];
  const std::size_t n =
      lms200::buildSwitchMode(mode, request, sizeof(request), options_.lms_address);
  core::Status status = transact(request, n, lms200::kReplySwitchMode, timeout_us, tries);
  if (!status.isOk()) return status;
  std::uint8_t result = 0xFF;
  if (lms200::decodeSwitchModeReply(reply_, &result) != lms200::CodecResult::kOk || result != 0) {
    return core::Status(
        core::StatusCode::kFailedPrecondition,
        "lms200: mode " + hexByte(mode) + " refused (result " + std::to_string(result) + ")");
  }
  return core::Status::ok();
}

core::Status Lms200Driver::detectBaud() {
  std::vector<int> candidates = {options_.baud};
  for (int b : options_.probe_bauds) {
    if (std::find(candidates.begin(), candidates.end(), b) == candidates.end()) {
      candidates.push_back(b);
    }
  }
  std::string tried;
  for (int baud : candidates) {
    if (stop_requested_.load()) break;
    tried += (tried.empty() ? "" : ", ") + std::to_string(baud);
    if (!port_->setBaud(baud).isOk()) continue;  // the adapter cannot do this rate
    sleepFor(options_.baud_settle_us);
    // 0x20 0x25 is harmless and stops a running stream (Player's probe).
    // Two tries at the configured and the power-on rate (a stream in flight or a damaged
    // reply can spoil the first), one elsewhere to keep the search short.
    const int tries = baud == options_.baud || baud == 9600 ? 2 : 1;
    core::Status status = simpleMode(lms200::kModeOnRequest, options_.reply_timeout_us, tries);
    if (status.isOk()) {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.detected_baud = baud;
      return status;
    }
    if (status.code() == core::StatusCode::kUnavailable) return status;
  }
  return unavailable("lms200: nothing answers at " + tried + " baud");
}

core::Status Lms200Driver::switchBaud(int baud) {
  const int old_baud = port_->baud();
  core::Status status;
  for (int attempt = 0; attempt < options_.tries && !stop_requested_.load(); ++attempt) {
    // The LMS answers at the old rate and then switches; if the answer was lost it may have
    // switched anyway, so every attempt ends with a probe at the new rate.
    status = simpleMode(lms200::baudModeCode(baud), options_.mode_timeout_us, 1);
    if (status.code() == core::StatusCode::kUnavailable) return status;
    core::Status set = port_->setBaud(baud);
    if (!set.isOk()) return set;
    sleepFor(options_.baud_settle_us);
    status = simpleMode(lms200::kModeOnRequest, options_.reply_timeout_us, options_.tries);
    if (status.isOk()) return status;
    port_->setBaud(old_baud);
    sleepFor(options_.baud_settle_us);
  }
  return unavailable("lms200: no answer after switching to " + std::to_string(baud) +
                     " baud: " + status.message());
}

core::Status Lms200Driver::initialise() {
  parser_.reset();
  core::Status status = detectBaud();
  if (!status.isOk()) return status;
  if (port_->baud() != options_.baud) {
    status = switchBaud(options_.baud);
    if (!status.isOk()) return status;
  }
  std::uint8_t request[64];
  std::size_t n = lms200::buildVariant(options_.angle_deg, options_.resolution_cdeg, request,
                                       sizeof(request), options_.lms_address);
  status = transact(request, n, lms200::kReplyVariant, options_.mode_timeout_us, options_.tries);
  if (!status.isOk()) return status;
  lms200::VariantReply variant;
  if (lms200::decodeVariantReply(reply_, &variant) != lms200::CodecResult::kOk ||
      !variant.accepted || variant.angle_deg != options_.angle_deg ||
      variant.resolution_cdeg != options_.resolution_cdeg) {
    return core::Status(core::StatusCode::kFailedPrecondition,
                        "lms200: variant " + std::to_string(options_.angle_deg) + "/" +
                            std::to_string(options_.resolution_cdeg) + " refused");
  }
  n = lms200::buildRequest(lms200::kCmdRequestConfig, request, sizeof(request),
                           options_.lms_address);
  status = transact(request, n, lms200::kReplyConfig, options_.reply_timeout_us, options_.tries);
  if (!status.isOk()) return status;
  lms200::ConfigBlock config;
  if (lms200::decodeConfigReply(reply_, &config) != lms200::CodecResult::kOk) {
    return core::dataLoss("lms200: malformed configuration reply");
  }
  if (lms200::rangeMask(config.measuringMode()) == 0) {
    return core::Status(
        core::StatusCode::kFailedPrecondition,
        "lms200: measuring mode " + hexByte(config.measuringMode()) + " delivers no ranges");
  }
  if (config.unit() != options_.unit) {
    // Units live in EEPROM: installation mode, then 0x77 with the whole block (§A5, §A11.8).
    n = lms200::buildInstallMode(options_.password.c_str(), request, sizeof(request),
                                 options_.lms_address);
    status =
        transact(request, n, lms200::kReplySwitchMode, options_.mode_timeout_us, options_.tries);
    if (!status.isOk()) return status;
    std::uint8_t result = 0xFF;
    if (lms200::decodeSwitchModeReply(reply_, &result) != lms200::CodecResult::kOk || result != 0) {
      return core::Status(core::StatusCode::kFailedPrecondition,
                          "lms200: installation mode refused (wrong password?)");
    }
    lms200::ConfigBlock desired = config;
    desired.setUnit(options_.unit);
    n = lms200::buildConfigure(desired, request, sizeof(request), options_.lms_address);
    status =
        transact(request, n, lms200::kReplyConfigure, options_.config_timeout_us, options_.tries);
    if (!status.isOk()) return status;
    bool accepted = false;
    if (lms200::decodeConfigureReply(reply_, &accepted, &config) != lms200::CodecResult::kOk ||
        !accepted || config.unit() != options_.unit) {
      return core::Status(core::StatusCode::kFailedPrecondition,
                          "lms200: configuration (units) refused");
    }
  }
  config_ = config;
  status = simpleMode(lms200::kModeContinuous, options_.mode_timeout_us, options_.tries);
  if (!status.isOk()) return status;
  parser_.reset();
  last_scan_us_ = clock_->now();
  reinit_needed_ = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.streaming = true;
    stats_.baud = port_->baud();
  }
  return core::Status::ok();
}

core::Status Lms200Driver::initialiseUntil(core::TimestampUs deadline_us) {
  std::int64_t backoff_us = options_.reinit_backoff_min_us;
  for (;;) {
    if (!port_->isOpen()) {
      core::Status reopened = port_->reopen();
      if (!reopened.isOk() && clock_->now() >= deadline_us) return reopened;
    }
    core::Status status = port_->isOpen() ? initialise() : unavailable("lms200: port closed");
    if (status.isOk() || stop_requested_.load()) return status;
    if (status.code() == core::StatusCode::kUnavailable &&
        status.message() == "lms200: device vanished") {
      port_->reopen();
    }
    const core::TimestampUs now = clock_->now();
    if (now >= deadline_us) return status;
    sleepFor(std::min(backoff_us, deadline_us - now));
    backoff_us = std::min(2 * backoff_us, options_.reinit_backoff_max_us);
  }
}

core::Status Lms200Driver::start() {
  if (running_.load()) return core::Status::ok();
  stop_requested_.store(false);
  core::Status status = initialiseUntil(clock_->now() + options_.startup_timeout_us);
  if (!status.isOk()) return status;
  initialised_ = true;
  running_.store(true);
  thread_ = std::thread([this] { readerLoop(); });
  return core::Status::ok();
}

void Lms200Driver::stop() {
  stop_requested_.store(true);
  if (thread_.joinable()) thread_.join();
  running_.store(false);
  if (!initialised_) return;
  initialised_ = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.streaming = false;
  }
  scan_ready_.notify_all();
  if (!port_->isOpen()) return;
  // Best effort: stop streaming, then leave the LMS at its power-on rate (§A11.9).
  stop_requested_.store(false);
  simpleMode(lms200::kModeOnRequest, options_.reply_timeout_us, 2);
  if (options_.return_to_9600_on_shutdown && port_->baud() != 9600) {
    if (simpleMode(lms200::kModeBaud9600, options_.reply_timeout_us, 2).isOk()) {
      port_->setBaud(9600);
    }
  }
  stop_requested_.store(true);
}

void Lms200Driver::readerLoop() {
  std::int64_t backoff_us = options_.reinit_backoff_min_us;
  while (!stop_requested_.load()) {
    if (reinit_needed_) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        stats_.streaming = false;
      }
      core::Status status = port_->isOpen() ? initialise() : unavailable("lms200: device vanished");
      if (status.isOk()) {
        std::lock_guard<std::mutex> lock(mutex_);
        stats_.reinitialisations += 1;
        backoff_us = options_.reinit_backoff_min_us;
        continue;
      }
      if (status.code() == core::StatusCode::kUnavailable &&
          status.message() == "lms200: device vanished") {
        port_->reopen();
      }
      syncParserStats();
      sleepFor(backoff_us);
      backoff_us = std::min(2 * backoff_us, options_.reinit_backoff_max_us);
      continue;
    }
    const long n = port_->read(chunk_, sizeof(chunk_), 20000);
    const core::TimestampUs now = clock_->now();
    if (n < 0) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        stats_.device_gone += 1;
      }
      port_->reopen();
      reinit_needed_ = true;
      continue;
    }
    if (n == 0) {
      parser_.expire(now);
    } else {
      std::size_t off = 0;
      while (off < static_cast<std::size_t>(n)) {
        off += parser_.feed(chunk_ + off, static_cast<std::size_t>(n) - off, now);
        for (auto e = parser_.next(); e != lms200::StreamParser::Event::kNone; e = parser_.next()) {
          if (e == lms200::StreamParser::Event::kTelegram) handleStreamTelegram(parser_.telegram());
        }
      }
    }
    if (!reinit_needed_ && clock_->now() - last_scan_us_ > streamTimeoutForBaud(port_->baud())) {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.stream_timeouts += 1;
      reinit_needed_ = true;
    }
    syncParserStats();
  }
}

void Lms200Driver::handleStreamTelegram(const lms200::Telegram& telegram) {
  if (telegram.command == lms200::kReplyPowerOn) {
    // The LMS rebooted (power glitch or reset): it is back at 9600 in mode 0x25.
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.power_on_telegrams += 1;
    reinit_needed_ = true;
    return;
  }
  if (telegram.command != lms200::kReplyValues) return;
  const lms200::CodecResult result = lms200::decodeMeasuredValues(
      telegram, config_.measuringMode(), config_.realTimeIndices(), &values_);
  if (result != lms200::CodecResult::kOk || values_.partial ||
      values_.count != options_.beamCount() || values_.unit != config_.unit()) {
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.bad_scans += 1;
    return;
  }
  // The last sweep ended about when the first byte arrived; stamp the middle of the
  // interlaced sweeps (between ARIA's and the ROS wrapper's heuristics, §A9).
  const double period_us = options_.interlace() * 1e6 / options_.sweep_hz;
  const core::TimestampUs stamp =
      telegram.first_byte_us - static_cast<core::TimestampUs>(period_us / 2);
  measuredValuesToScan(values_, options_, stamp, &scratch_);
  last_scan_us_ = clock_->now();
  publish(scratch_);
}

void Lms200Driver::publish(const core::Scan& scan) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (queue_count_ == kQueueSize) {
      queue_head_ = (queue_head_ + 1) % kQueueSize;
      queue_count_ -= 1;
      stats_.dropped_scans += 1;
    }
    queue_[(queue_head_ + queue_count_) % kQueueSize] = scan;
    queue_count_ += 1;
    stats_.scans += 1;
  }
  scan_ready_.notify_one();
}

core::Status Lms200Driver::next(core::Scan* scan, std::int64_t timeout_us) {
  std::unique_lock<std::mutex> lock(mutex_);
  scan_ready_.wait_for(lock, std::chrono::microseconds(std::max<std::int64_t>(timeout_us, 0)),
                       [this] { return queue_count_ > 0; });
  if (queue_count_ > 0) {
    *scan = queue_[queue_head_];
    queue_head_ = (queue_head_ + 1) % kQueueSize;
    queue_count_ -= 1;
    return core::Status::ok();
  }
  if (!stats_.streaming) return core::Status(core::StatusCode::kUnavailable, "reinitialising");
  return core::Status(core::StatusCode::kTimeout, "no scan");
}

Lms200DriverStats Lms200Driver::detailedStats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

LaserStats Lms200Driver::stats() const {
  const Lms200DriverStats s = detailedStats();
  LaserStats out;
  out.scans = s.scans;
  out.crc_errors = s.crc_errors;
  out.framing_errors = s.garbage_bytes + s.length_errors + s.bad_scans + s.interbyte_timeouts;
  out.timeouts = s.stream_timeouts + s.request_timeouts;
  out.reinitialisations = s.reinitialisations;
  return out;
}

}  // namespace deltamap::hal
