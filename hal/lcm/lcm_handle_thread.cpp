#include "hal/lcm/lcm_handle_thread.h"

#include <chrono>

namespace deltamap::hal {

LcmHandleThread::LcmHandleThread(::lcm::LCM* lcm, int poll_timeout_ms)
    : lcm_(lcm), poll_timeout_ms_(poll_timeout_ms > 0 ? poll_timeout_ms : 1) {
  thread_ = std::thread([this] { run(); });
}

LcmHandleThread::~LcmHandleThread() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

void LcmHandleThread::run() {
  while (!stop_.load()) {
    const int r = lcm_->handleTimeout(poll_timeout_ms_);
    if (r > 0) {
      handled_.fetch_add(1, std::memory_order_relaxed);
    } else if (r < 0) {
      errors_.fetch_add(1, std::memory_order_relaxed);
      // Do not spin on a broken LCM instance.
      std::this_thread::sleep_for(std::chrono::milliseconds(poll_timeout_ms_));
    }
  }
}

}  // namespace deltamap::hal
