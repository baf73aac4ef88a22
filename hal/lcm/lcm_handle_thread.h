#pragma once

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <cstdint>
#include <thread>

namespace deltamap::hal {

// Runs lcm->handleTimeout() on its own thread until destroyed: the dispatch thread the LCM HAL
// classes need (their callbacks run on it). Destroy it before the objects it dispatches to.
class LcmHandleThread {
 public:
  // Starts the thread; poll_timeout_ms bounds how long stopping can take.
  explicit LcmHandleThread(::lcm::LCM* lcm, int poll_timeout_ms = 20);
  // Stops and joins the thread.
  ~LcmHandleThread();
  LcmHandleThread(const LcmHandleThread&) = delete;
  LcmHandleThread& operator=(const LcmHandleThread&) = delete;
  // Messages dispatched so far (handleTimeout calls that returned > 0).
  std::uint64_t handled() const { return handled_.load(std::memory_order_relaxed); }
  // handleTimeout calls that returned an error.
  std::uint64_t errors() const { return errors_.load(std::memory_order_relaxed); }

 private:
  void run();
  ::lcm::LCM* lcm_;
  const int poll_timeout_ms_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> handled_{0};
  std::atomic<std::uint64_t> errors_{0};
  std::thread thread_;
};

}  // namespace deltamap::hal
