#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <vector>

#include "core/types/status.h"
#include "hal/interfaces/serial_port.h"

namespace deltamap::hal {

// In-memory SerialPort for driver unit tests: bytes pushed by the test (the "device") are read
// by the driver; every write is recorded and handed to an optional hook (a scripted device),
// called on the writer's thread without the port's lock held.
class FakeSerialPort final : public SerialPort {
 public:
  using WriteHook = std::function<void(const std::uint8_t* data, std::size_t size)>;

  void setWriteHook(WriteHook hook) {
    std::lock_guard<std::mutex> lock(mutex_);
    hook_ = std::move(hook);
  }
  // Device side: queues bytes for the driver to read.
  void pushToDriver(const std::uint8_t* data, std::size_t size) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      to_driver_.insert(to_driver_.end(), data, data + size);
    }
    cv_.notify_all();
  }
  std::vector<std::uint8_t> written() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return written_;
  }
  // While vanished, read() returns -1 and write() fails, until reopen().
  void setVanished(bool vanished) {
    std::lock_guard<std::mutex> lock(mutex_);
    vanished_ = vanished;
  }
  int flushes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return flushes_;
  }
  int reopens() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return reopens_;
  }

  core::Status setBaud(int baud) override {
    std::lock_guard<std::mutex> lock(mutex_);
    baud_ = baud;
    return core::Status::ok();
  }
  int baud() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return baud_;
  }
  core::Status write(const std::uint8_t* data, std::size_t size) override {
    WriteHook hook;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (vanished_) return core::Status(core::StatusCode::kIoError, "vanished");
      written_.insert(written_.end(), data, data + size);
      hook = hook_;
    }
    if (hook) hook(data, size);
    return core::Status::ok();
  }
  long read(std::uint8_t* buffer, std::size_t capacity, std::int64_t timeout_us) override {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, std::chrono::microseconds(timeout_us),
                 [this] { return vanished_ || !to_driver_.empty(); });
    if (vanished_) return -1;
    const std::size_t n = std::min(capacity, to_driver_.size());
    std::copy(to_driver_.begin(), to_driver_.begin() + static_cast<long>(n), buffer);
    to_driver_.erase(to_driver_.begin(), to_driver_.begin() + static_cast<long>(n));
    return static_cast<long>(n);
  }
  core::Status flush() override {
    std::lock_guard<std::mutex> lock(mutex_);
    to_driver_.clear();
    ++flushes_;
    return core::Status::ok();
  }
  core::Status reopen() override {
    std::lock_guard<std::mutex> lock(mutex_);
    vanished_ = false;
    to_driver_.clear();
    ++reopens_;
    return core::Status::ok();
  }
  bool isOpen() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return !vanished_;
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::uint8_t> to_driver_;
  std::vector<std::uint8_t> written_;
  WriteHook hook_;
  int baud_ = 9600;
  bool vanished_ = false;
  int flushes_ = 0;
  int reopens_ = 0;
};

}  // namespace deltamap::hal
