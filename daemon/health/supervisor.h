#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

#include "core/types/time.h"
#include "daemon/health/log_ring.h"
#include "daemon/health/process_usage.h"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/mobile_base.h"

namespace deltamap::daemon {

// What the real-time loop shows the supervisor (atomics, written by the loop only).
struct LoopHeartbeat {
  // Robot-clock time at which the loop started processing the current scan; -1 while it waits
  // for the next one (waiting is the laser fault rule's business, not the watchdog's).
  std::atomic<core::TimestampUs> busy_since_us{-1};
  std::atomic<std::uint64_t> cycles{0};  // completed loop cycles
};

struct SupervisorOptions {
  std::int64_t deadline_us = 500000;       // robot clock: a cycle busy this long stops the base
  std::int64_t check_period_us = 20000;    // real time between checks
  std::int64_t usage_period_us = 1000000;  // real time between CPU / RSS readings
  bool systemd_notify = true;  // READY=1 / WATCHDOG=1 / STOPPING=1 when run under systemd
  const char* log_prefix = "deltamapd";
};

// The daemon's supervisor thread: stops the base when the real-time loop misses its deadline
// (a cycle stuck processing one scan; the drivers' keep-alives would otherwise keep repeating
// the last command), pets the systemd watchdog (sd_notify WATCHDOG=1) only while the loop
// completes cycles, so systemd restarts a hung daemon, samples CPU load and RSS for the status
// message, and prints the loop's log lines (LogRing) to stderr.
class Supervisor {
 public:
  // clock, base, heartbeat and log must outlive the supervisor; base may be null (tests).
  Supervisor(const SupervisorOptions& options, hal::Clock* clock, hal::MobileBase* base,
             LoopHeartbeat* heartbeat, LogRing* log);
  ~Supervisor();
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  void start();
  // Stops the thread (prints what is left in the log ring). Idempotent.
  void stop();

  // Tells systemd start-up is over / shutdown began (no-op outside systemd).
  void notifyReady();
  void notifyStopping();

  std::uint64_t watchdogStops() const { return watchdog_stops_.load(std::memory_order_relaxed); }
  std::uint64_t watchdogPets() const { return pets_.load(std::memory_order_relaxed); }
  std::int64_t cpuPermille() const { return cpu_permille_.load(std::memory_order_relaxed); }
  std::int64_t rssKb() const { return rss_kb_.load(std::memory_order_relaxed); }
  // Whether systemd asked for watchdog notifications (WATCHDOG_USEC) and at which period.
  std::int64_t systemdWatchdogUs() const { return systemd_watchdog_us_; }

  // One check, as the thread does it (tests call it directly without start()).
  void checkOnce();
  // Prints every pending loop log line to stderr.
  void drainLog();

 private:
  void run();
  void sampleUsage();

  const SupervisorOptions options_;
  hal::Clock* clock_;
  hal::MobileBase* base_;
  LoopHeartbeat* heartbeat_;
  LogRing* log_;
  hal::SteadyClock wall_;
  std::int64_t systemd_watchdog_us_ = 0;
  core::TimestampUs tripped_for_ = -2;  // busy_since value already acted on
  std::uint64_t last_cycles_ = 0;
  core::TimestampUs last_pet_wall_us_ = 0;
  core::TimestampUs last_usage_wall_us_ = 0;
  ProcessUsage last_usage_;
  std::atomic<std::uint64_t> watchdog_stops_{0};
  std::atomic<std::uint64_t> pets_{0};
  std::atomic<std::int64_t> cpu_permille_{0};
  std::atomic<std::int64_t> rss_kb_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace deltamap::daemon
