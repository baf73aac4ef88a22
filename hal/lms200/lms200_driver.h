#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/types/scan.h"
#include "core/types/status.h"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/laser_scanner.h"
#include "hal/interfaces/serial_port.h"
#include "hal/lms200/lms200_codec.h"

namespace deltamap::hal {

// Settings of the LMS200 driver, validated once (defaults follow spec §A5/§A9/§A11).
struct Lms200Options {
  int baud = 38400;                       // line rate to run at: 9600, 19200, 38400 or 500000
  int angle_deg = 180;                    // 180 or 100
  int resolution_cdeg = 100;              // 100, 50 or 25 (1/100 degree; 25 only with 100 degrees)
  lms200::Unit unit = lms200::Unit::kMm;  // kMm (8.18 m max) or kCm (81.8 m max)
  std::uint8_t lms_address = 0;
  std::string password = "SICK_LMS";
  int tries = 3;                               // attempts per request (§A11.4)
  std::int64_t reply_timeout_us = 1000000;     // simple requests (sicktoolbox 1 s)
  std::int64_t mode_timeout_us = 3000000;      // mode / variant switches (3 s)
  std::int64_t config_timeout_us = 15000000;   // EEPROM write 0x77 (15 s)
  std::int64_t baud_settle_us = 250000;        // wait after changing the host rate
  std::int64_t startup_timeout_us = 40000000;  // keep trying at start-up (power-on ~30 s)
  std::int64_t stream_timeout_us = 0;  // silence that triggers re-init; 0 = from baud and scan size
  std::int64_t reinit_backoff_min_us = 100000;
  std::int64_t reinit_backoff_max_us = 5000000;
  double sweep_hz = 75.0;  // mirror rate used for timestamps
  double range_min_m = 0.0;
  double range_max_m = 80.0;               // capped by the encoding limit of the unit
  bool return_to_9600_on_shutdown = true;  // §A11.9
  std::vector<int> probe_bauds = {9600, 19200, 38400, 500000};  // after the configured rate

  // Ok, or invalid_argument naming the first bad field.
  core::Status validate() const;
  // Values per scan of the configured variant (181, 361, 101, 201 or 401).
  int beamCount() const { return lms200::valueCount(angle_deg, resolution_cdeg); }
  // Sweeps per complete scan: 1, 2 (0.5 degree) or 4 (0.25 degree).
  int interlace() const { return resolution_cdeg == 25 ? 4 : resolution_cdeg == 50 ? 2 : 1; }
};

// Everything the LMS200 driver counts (LaserStats is the common subset).
struct Lms200DriverStats {
  std::uint64_t scans = 0;
  std::uint64_t crc_errors = 0;
  std::uint64_t garbage_bytes = 0;
  std::uint64_t length_errors = 0;
  std::uint64_t bad_scans = 0;           // good CRC but wrong count / unit / partial flag
  std::uint64_t interbyte_timeouts = 0;  // partial telegrams dropped after 35 ms
  std::uint64_t stream_timeouts = 0;     // streams gone silent
  std::uint64_t request_timeouts = 0;
  std::uint64_t naks = 0;
  std::uint64_t power_on_telegrams = 0;  // 0x90 seen (device reset)
  std::uint64_t device_gone = 0;         // read() reported the device vanished
  std::uint64_t reinitialisations = 0;   // successful re-initialisations after start()
  std::uint64_t dropped_scans = 0;       // scans overwritten before next() took them
  int baud = 0;                          // host line rate now
  int detected_baud = 0;                 // rate the LMS answered at during the last init
  bool streaming = false;
};

// Converts decoded values to a core::Scan (pure; used by the driver and benchmarks): ranges
// in m, first value at the right end (angle -angle/2), counter-clockwise, flags for special
// values.
void measuredValuesToScan(const lms200::MeasuredValues& values, const Lms200Options& options,
                          core::TimestampUs stamp_us, core::Scan* scan);

// SICK LMS200 behind a SerialPort (spec Part A): finds the device's baud, switches to the
// configured rate, sets variant and units, starts continuous output and delivers verified
// scans; re-initialises by itself with backoff after a reset (0x90), silence or a vanished
// device, and returns the LMS to 9600 baud on stop().
class Lms200Driver final : public LaserScanner {
 public:
  // port and clock must outlive the driver.
  static core::Result<std::unique_ptr<Lms200Driver>> create(SerialPort* port, Clock* clock,
                                                            const Lms200Options& options);
  ~Lms200Driver() override;
  Lms200Driver(const Lms200Driver&) = delete;
  Lms200Driver& operator=(const Lms200Driver&) = delete;

  // Initialises the device (retrying until startup_timeout_us) and starts the reader thread;
  // kUnavailable with a one-line reason if nothing answers.
  core::Status start();
  // Stops the reader thread, stops streaming and (optionally) returns the LMS to 9600 baud.
  void stop();

  // Waits up to timeout_us for the next verified scan; kTimeout when none came while
  // streaming, kUnavailable while the device is being re-initialised.
  core::Status next(core::Scan* scan, std::int64_t timeout_us) override;
  LaserStats stats() const override;
  Lms200DriverStats detailedStats() const;
  const Lms200Options& options() const { return options_; }
  // Silence after which the stream counts as dead (options or derived from baud).
  std::int64_t streamTimeoutUs() const;
  // The same for a given line rate.
  std::int64_t streamTimeoutForBaud(int baud) const;

 private:
  Lms200Driver(SerialPort* port, Clock* clock, const Lms200Options& options);

  core::Status initialise();
  core::Status initialiseUntil(core::TimestampUs deadline_us);
  core::Status detectBaud();
  core::Status switchBaud(int baud);
  // Sends request and waits for a reply with code expected_reply; the reply is copied to
  // reply_copy_ and described by reply_.
  core::Status transact(const std::uint8_t* request, std::size_t size, std::uint8_t expected_reply,
                        std::int64_t timeout_us, int tries);
  std::uint64_t damagedTelegrams() const;
  core::Status simpleMode(std::uint8_t mode, std::int64_t timeout_us, int tries);
  void readerLoop();
  void handleStreamTelegram(const lms200::Telegram& telegram);
  void publish(const core::Scan& scan);
  void sleepFor(std::int64_t duration_us);
  void syncParserStats();

  SerialPort* port_;
  Clock* clock_;
  const Lms200Options options_;

  // Reader state (owned by the thread running initialise / readerLoop).
  std::uint8_t rx_buffer_[lms200::kMaxTelegramBytes];
  lms200::StreamParser parser_;
  std::uint8_t chunk_[1024];
  std::uint8_t reply_copy_[lms200::kMaxTelegramBytes];
  lms200::Telegram reply_;
  lms200::ConfigBlock config_;
  lms200::MeasuredValues values_;
  core::Scan scratch_;
  bool reinit_needed_ = false;
  core::TimestampUs last_scan_us_ = 0;

  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_requested_{false};
  bool initialised_ = false;  // start() succeeded; stop() talks to the device

  mutable std::mutex mutex_;
  std::condition_variable scan_ready_;
  static constexpr int kQueueSize = 4;
  std::array<core::Scan, kQueueSize> queue_{};
  int queue_head_ = 0;
  int queue_count_ = 0;
  Lms200DriverStats stats_;  // guarded by mutex_
};

}  // namespace deltamap::hal
