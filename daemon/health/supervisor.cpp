#include "daemon/health/supervisor.h"

#include <systemd/sd-daemon.h>

#include <chrono>
#include <cstdio>

namespace deltamap::daemon {

Supervisor::Supervisor(const SupervisorOptions& options, hal::Clock* clock, hal::MobileBase* base,
                       LoopHeartbeat* heartbeat, LogRing* log)
    : options_(options), clock_(clock), base_(base), heartbeat_(heartbeat), log_(log) {
  std::uint64_t usec = 0;
  if (options_.systemd_notify && sd_watchdog_enabled(0, &usec) > 0) {
    systemd_watchdog_us_ = static_cast<std::int64_t>(usec);
  }
  last_usage_ = readProcessUsage();
  last_usage_wall_us_ = wall_.now();
  rss_kb_.store(last_usage_.rss_kb);
}

Supervisor::~Supervisor() { stop(); }

void Supervisor::start() {
  if (thread_.joinable()) return;
  thread_ = std::thread([this] { run(); });
}

void Supervisor::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  drainLog();
}

void Supervisor::notifyReady() {
  if (options_.systemd_notify) sd_notify(0, "READY=1");
}

void Supervisor::notifyStopping() {
  if (options_.systemd_notify) sd_notify(0, "STOPPING=1");
}

void Supervisor::drainLog() {
  if (log_ == nullptr) return;
  LogLine line;
  while (log_->pop(&line)) std::fprintf(stderr, "%s: %s\n", options_.log_prefix, line.text);
}

void Supervisor::sampleUsage() {
  const core::TimestampUs now = wall_.now();
  if (now - last_usage_wall_us_ < options_.usage_period_us) return;
  const ProcessUsage u = readProcessUsage();
  cpu_permille_.store(daemon::cpuPermille(last_usage_, u, now - last_usage_wall_us_),
                      std::memory_order_relaxed);
  rss_kb_.store(u.rss_kb, std::memory_order_relaxed);
  last_usage_ = u;
  last_usage_wall_us_ = now;
}

void Supervisor::checkOnce() {
  const core::TimestampUs busy_since = heartbeat_->busy_since_us.load(std::memory_order_acquire);
  if (busy_since >= 0 && busy_since != tripped_for_ &&
      clock_->now() - busy_since > options_.deadline_us) {
    tripped_for_ = busy_since;
    if (base_ != nullptr) base_->stop();
    watchdog_stops_.fetch_add(1, std::memory_order_relaxed);
    std::fprintf(stderr, "%s: loop missed its deadline (busy %.3f s > %.3f s): base stopped\n",
                 options_.log_prefix, core::usToSeconds(clock_->now() - busy_since),
                 core::usToSeconds(options_.deadline_us));
  }
  const std::uint64_t cycles = heartbeat_->cycles.load(std::memory_order_relaxed);
  const core::TimestampUs wall_now = wall_.now();
  if (cycles != last_cycles_ &&
      (systemd_watchdog_us_ == 0 || wall_now - last_pet_wall_us_ >= systemd_watchdog_us_ / 4)) {
    last_cycles_ = cycles;
    last_pet_wall_us_ = wall_now;
    if (systemd_watchdog_us_ > 0) sd_notify(0, "WATCHDOG=1");
    pets_.fetch_add(1, std::memory_order_relaxed);
  }
  sampleUsage();
  drainLog();
}

void Supervisor::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_) {
    wake_.wait_for(lock, std::chrono::microseconds(options_.check_period_us),
                   [this] { return stop_; });
    if (stop_) break;
    lock.unlock();
    checkOnce();
    lock.lock();
  }
}

}  // namespace deltamap::daemon
