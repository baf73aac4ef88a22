#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>

#include "core/types/status.h"
#include "core/types/time.h"
#include "hal/interfaces/clock.h"
#include "hal/lms200/lms200_codec.h"
#include "hal/serial/pty.h"

namespace deltamap::sim {

// Where the emulated LMS200 gets its ranges: fills ranges_m[0..count) for beams at
// angle_min_rad + i * angle_increment_rad (laser frame, counter-clockwise) at time t.
// NaN means "no valid measurement", a negative value dazzle, +inf (or beyond the encoding
// limit) "above maximum range".
class Lms200RangeSource {
 public:
  virtual ~Lms200RangeSource();
  virtual void ranges(core::TimestampUs t, double angle_min_rad, double angle_increment_rad,
                      int count, float* ranges_m) = 0;
};

// A fixed scene: the laser at (0, 0) inside an axis-aligned rectangular room, with an
// optional round pillar; deterministic and time-independent.
class RoomRangeSource final : public Lms200RangeSource {
 public:
  // Room spans x in [-back_m, front_m], y in [-right_m, left_m]; pillar centre and radius in m.
  RoomRangeSource(double front_m, double back_m, double left_m, double right_m,
                  double pillar_x_m = 2.0, double pillar_y_m = 0.5, double pillar_radius_m = 0.3);
  void ranges(core::TimestampUs t, double angle_min_rad, double angle_increment_rad, int count,
              float* ranges_m) override;

 private:
  double front_m_, back_m_, left_m_, right_m_;
  double pillar_x_m_, pillar_y_m_, pillar_radius_m_;
};

// Emulator behaviour that does not change while it runs.
struct Lms200EmulatorOptions {
  std::int64_t power_on_delay_us = 0;   // deaf and silent after start()/reset (real: ~30 s)
  bool send_power_on_telegram = true;   // emit 0x90 when ready (content: spec C2, our choice)
  double sweep_hz = 75.0;               // mirror rate; interlaced scans take 2 or 4 sweeps
  int permanent_baud = 9600;            // rate after power-on (0x66 stores another)
  std::int64_t configure_delay_us = 0;  // time the 0x77 EEPROM write takes before 0xF7
  std::uint8_t lms_address = 0;
  hal::lms200::ConfigBlock config = hal::lms200::ConfigBlock::factoryDefault();
  int angle_deg = 180;  // variant after power-on
  int resolution_cdeg = 100;
  std::uint32_t seed = 1;  // fault and garbling randomness
  // Bytes are written to the pty when due at the line rate; a lookahead writes them up to
  // this much earlier, so a descheduled emulator thread on a loaded machine does not open
  // gaps longer than the driver's 35 ms inter-byte timeout (0: strict pacing).
  std::int64_t tx_lookahead_us = 0;

  core::Status validate() const;
};

// Faults applied to telegrams the emulator sends (probabilities per telegram, 0..1).
struct Lms200Faults {
  double flip_probability = 0.0;   // flip one random bit of one random byte
  double drop_probability = 0.0;   // lose one random byte
  double stall_probability = 0.0;  // go silent for stall_us before sending the telegram
  std::int64_t stall_us = 100000;
};

// Counters of what the emulator did.
struct Lms200EmulatorStats {
  std::uint64_t requests = 0;          // host telegrams with a good CRC
  std::uint64_t naks = 0;              // NAKs sent for bad host telegrams
  std::uint64_t scans_sent = 0;        // 0xB0 telegrams queued (continuous and on request)
  std::uint64_t scans_dropped = 0;     // completed scans the line had no time for
  std::uint64_t mismatched_bytes = 0;  // host bytes ignored because its baud differs
  std::uint64_t garbled_bytes = 0;     // bytes sent while the host listened at another baud
  std::uint64_t flips = 0;
  std::uint64_t drops = 0;
  std::uint64_t stalls = 0;
  std::uint64_t resets = 0;
  std::uint64_t baud_changes = 0;
  std::uint64_t config_writes = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t bytes_lost = 0;  // the pty's input queue was full (host not reading)
};

// A SICK LMS200 on the master side of a pty, byte for byte (spec §A12): powers on at the
// permanent baud in mode 0x25, answers requests with ACK + reply, switches baud after replying
// at the old rate, streams 0xB0 scans in mode 0x24 at the mirror rate but never faster than the
// line allows, NAKs bad CRCs, and ignores / garbles bytes when the host's termios speed on the
// slave differs from its own. Runs on its own thread; time comes from a hal::Clock.
class Lms200Emulator {
 public:
  // Opens the pty. clock and source must outlive the emulator.
  static core::Result<std::unique_ptr<Lms200Emulator>> create(hal::Clock* clock,
                                                              Lms200RangeSource* source,
                                                              const Lms200EmulatorOptions& options);
  ~Lms200Emulator();
  Lms200Emulator(const Lms200Emulator&) = delete;
  Lms200Emulator& operator=(const Lms200Emulator&) = delete;

  // Path a driver opens (the pty slave).
  const std::string& slavePath() const { return pty_->slavePath(); }
  // Publishes the slave at link_path (a symlink, removed when the emulator goes).
  core::Status linkSlave(const std::string& link_path) { return pty_->linkSlave(link_path); }

  // Powers the device on (starts the thread); stop() powers it off.
  void start();
  void stop();

  // Replaces the fault probabilities (thread-safe).
  void setFaults(const Lms200Faults& faults);
  // Makes the device silent and deaf for duration_us from now (a stalled unit).
  void stallFor(std::int64_t duration_us);
  // Resets the device as after a power cycle: output stops mid-telegram, baud back to the
  // permanent rate, mode 0x25, variant default; after power_on_delay_us it sends 0x90.
  void triggerReset();

  Lms200EmulatorStats stats() const;
  // Current device line rate (bits per second).
  int deviceBaud() const { return device_baud_.load(); }
  // Current operating mode byte (0x24 streaming, 0x25 on request, 0x00 installation).
  std::uint8_t mode() const { return mode_.load(); }
  // The configuration block now in force.
  hal::lms200::ConfigBlock config() const;

 private:
  Lms200Emulator(hal::Clock* clock, Lms200RangeSource* source, const Lms200EmulatorOptions& options,
                 std::unique_ptr<hal::PtyDevice> pty);
  void run();
  void powerOn(core::TimestampUs now_us);
  void handleInput(core::TimestampUs now_us);
  void handleRequest(const hal::lms200::Telegram& request, core::TimestampUs now_us);
  void queueBytes(const std::uint8_t* data, std::size_t size);
  void queueTelegram(const std::uint8_t* data, std::size_t size, bool with_ack);
  void queueReply(std::uint8_t code, const std::uint8_t* data, std::size_t size, bool with_ack);
  void queueScan(core::TimestampUs now_us, bool with_ack);
  void pumpOutput(core::TimestampUs now_us);
  int hostBaud() const;
  bool lineIdle(core::TimestampUs now_us) const;
  core::TimestampUs scanPeriodUs() const;

  hal::Clock* clock_;
  Lms200RangeSource* source_;
  const Lms200EmulatorOptions options_;
  std::unique_ptr<hal::PtyDevice> pty_;

  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<int> device_baud_{9600};
  std::atomic<std::uint8_t> mode_{hal::lms200::kModeOnRequest};

  // Requests from other threads, applied by the emulator thread.
  mutable std::mutex control_mutex_;
  Lms200Faults faults_;
  Lms200Faults faults_copy_;  // emulator thread's copy
  std::int64_t stall_request_us_ = 0;
  bool reset_request_ = false;
  Lms200EmulatorStats stats_;        // snapshot for stats()
  hal::lms200::ConfigBlock config_;  // snapshot for config()
  Lms200EmulatorStats local_stats_;  // emulator thread's counters
  hal::lms200::ConfigBlock local_config_;

  // Emulator-thread state.
  std::uint8_t rx_buffer_[hal::lms200::kMaxTelegramBytes];
  hal::lms200::StreamParser parser_;
  static constexpr std::size_t kTxCapacity = 8192;
  std::uint8_t tx_[kTxCapacity];
  std::size_t tx_head_ = 0;
  std::size_t tx_size_ = 0;
  double tx_next_byte_us_ = 0.0;
  core::TimestampUs ready_at_us_ = 0;  // power-on completes
  bool powered_ = false;
  core::TimestampUs silent_until_us_ = 0;
  int pending_baud_ = 0;
  bool pending_reset_ = false;
  core::TimestampUs next_scan_us_ = 0;
  int angle_deg_ = 180;
  int resolution_cdeg_ = 100;
  bool installation_ = false;
  int permanent_baud_ = 9600;
  std::uint8_t deferred_[64];
  std::size_t deferred_size_ = 0;
  core::TimestampUs deferred_at_us_ = 0;
  std::uint64_t seen_crc_errors_ = 0;
  std::mt19937 rng_;
  float ranges_m_[hal::lms200::kMaxValues];
  std::uint16_t values_[hal::lms200::kMaxValues];
};

}  // namespace deltamap::sim
