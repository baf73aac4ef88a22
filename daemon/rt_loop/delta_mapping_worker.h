#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include "core/delta_mapper/local_delta_mapping.h"

namespace deltamap::daemon {

struct WorkerStats {
  std::uint64_t jobs_run = 0;
  std::int64_t last_run_us = 0;  // wall time of the last job
  std::int64_t max_run_us = 0;
};

// The Δ-mapping worker thread (paper Algorithm 1, lines 10-14 off the real-time path): the loop
// fills the one job object (DeltaMapper::takeJob) while the worker is idle, submits it, keeps
// processing scans, and applies the result (DeltaMapper::applyJob) once finished(). Hand-over
// is an atomic state (idle → queued → running → done → idle): the loop never waits for the
// worker, so a slow job never delays a scan. The worker runs at a lower scheduling priority
// (nice +10) than the loop and returns the freed heap to the system after each job
// (malloc_trim), so long runs keep a flat RSS.
class DeltaMappingWorker {
 public:
  // Runs a job; by default job->run(). Tests wrap it (a slow job, a job that blocks).
  using Runner = std::function<void(core::LocalDeltaMappingJob*)>;

  explicit DeltaMappingWorker(std::unique_ptr<core::LocalDeltaMappingJob> job,
                              Runner runner = nullptr);
  // Waits for a running job to finish, then joins.
  ~DeltaMappingWorker();
  DeltaMappingWorker(const DeltaMappingWorker&) = delete;
  DeltaMappingWorker& operator=(const DeltaMappingWorker&) = delete;

  // Loop thread. idle(): the job may be (re)filled; job(): the job object (fill only while
  // idle, read only while finished); submit(): start running the filled job; finished(): the
  // result is ready; release(): the result was applied, back to idle.
  bool idle() const { return state_.load(std::memory_order_acquire) == kIdle; }
  core::LocalDeltaMappingJob* job() { return job_.get(); }
  void submit();
  bool finished() const { return state_.load(std::memory_order_acquire) == kDone; }
  void release() { state_.store(kIdle, std::memory_order_release); }
  // True while a submitted job has not finished.
  bool busy() const {
    const int s = state_.load(std::memory_order_acquire);
    return s == kQueued || s == kRunning;
  }
  // Stops the thread after the current job (idempotent).
  void stop();
  WorkerStats stats() const;

 private:
  enum State : int { kIdle = 0, kQueued = 1, kRunning = 2, kDone = 3 };
  void run();

  std::unique_ptr<core::LocalDeltaMappingJob> job_;
  Runner runner_;
  std::atomic<int> state_{kIdle};
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;  // guarded by mutex_
  WorkerStats stats_;  // guarded by mutex_
  std::thread thread_;
};

}  // namespace deltamap::daemon
