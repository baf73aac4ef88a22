#include "daemon/rt_loop/delta_mapping_worker.h"

#include <malloc.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>

namespace deltamap::daemon {

DeltaMappingWorker::DeltaMappingWorker(std::unique_ptr<core::LocalDeltaMappingJob> job,
                                       Runner runner)
    : job_(std::move(job)), runner_(std::move(runner)) {
  thread_ = std::thread([this] { run(); });
}

DeltaMappingWorker::~DeltaMappingWorker() { stop(); }

void DeltaMappingWorker::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void DeltaMappingWorker::submit() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.store(kQueued, std::memory_order_release);
  }
  wake_.notify_one();
}

WorkerStats DeltaMappingWorker::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

void DeltaMappingWorker::run() {
  // Lower priority than the real-time loop (Linux: per-thread nice value).
  setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), 10);
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || state_.load() == kQueued; });
    if (state_.load() == kQueued) {
      state_.store(kRunning, std::memory_order_release);
      lock.unlock();
      const auto t0 = std::chrono::steady_clock::now();
      if (runner_) {
        runner_(job_.get());
      } else {
        job_->run();
      }
      const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::steady_clock::now() - t0)
                          .count();
      // The job's scratch (Ceres problem, Δ-map rendering) is freed by now: hand the free pages
      // back (glibc keeps them in the arena otherwise, and episodes of different sizes made
      // the daemon's RSS wander by a few MB over hours). Off the real-time path.
      malloc_trim(0);
      lock.lock();
      ++stats_.jobs_run;
      stats_.last_run_us = us;
      stats_.max_run_us = std::max<std::int64_t>(stats_.max_run_us, us);
      state_.store(kDone, std::memory_order_release);
      continue;
    }
    if (stop_) return;
  }
}

}  // namespace deltamap::daemon
