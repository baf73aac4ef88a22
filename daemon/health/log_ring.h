#pragma once

#include <cstdarg>
#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "core/common/spsc_ring.h"

namespace deltamap::daemon {

// One formatted log line from a thread that must not allocate or block (the real-time loop).
struct LogLine {
  char text[240] = {};
};

// Log lines from the real-time loop to whoever prints them (the supervisor thread): snprintf
// into a fixed slot of a bounded lock-free ring, never a heap allocation, never a lock; when
// the ring is full the line is dropped and counted.
class LogRing {
 public:
  // Loop thread (single producer).
  __attribute__((format(printf, 2, 3))) void post(const char* format, ...) {
    va_list args;
    va_start(args, format);
    std::vsnprintf(scratch_.text, sizeof(scratch_.text), format, args);
    va_end(args);
    ring_.push(scratch_);
  }
  // Printing thread (single consumer): the oldest line; false when none.
  bool pop(LogLine* line) { return ring_.pop(line); }
  std::uint64_t dropped() const { return ring_.dropped(); }

 private:
  LogLine scratch_;
  core::SpscRing<LogLine, 64> ring_;
};

}  // namespace deltamap::daemon
