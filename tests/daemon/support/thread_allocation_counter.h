#pragma once

#include <cstdint>

namespace deltamap::daemon::testing {

// Counts C++ heap allocations (replaced global operator new) made by the calling thread while
// the scope is active, so a test can show that one thread (the real-time loop) allocates
// nothing in its steady state while other threads (the Δ-mapping worker, LCM, drivers) do
// what they like. Linking deltamap_test_daemon_support replaces operator new/delete for the
// whole test binary (do not link tests/support's counter as well). malloc from C code (liblcm)
// is not seen.
class ThreadAllocationScope {
 public:
  ThreadAllocationScope();
  ~ThreadAllocationScope();
  ThreadAllocationScope(const ThreadAllocationScope&) = delete;
  ThreadAllocationScope& operator=(const ThreadAllocationScope&) = delete;
  // operator new calls made by this thread since the scope began.
  std::int64_t count() const;

 private:
  std::int64_t start_;
};

}  // namespace deltamap::daemon::testing
