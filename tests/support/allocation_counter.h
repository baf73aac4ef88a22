#pragma once

#include <cstdint>

namespace deltamap::testing_support {

// Counts C++ heap allocations (replaced global operator new) while a scope is active, so a
// test can show that a steady-state path allocates nothing (STYLE.md habit 6). Linking
// deltamap_test_support replaces operator new/delete for the whole test binary.
class AllocationScope {
 public:
  AllocationScope();
  ~AllocationScope();
  AllocationScope(const AllocationScope&) = delete;
  AllocationScope& operator=(const AllocationScope&) = delete;
  // operator new calls since the scope began.
  std::int64_t count() const;

 private:
  std::int64_t start_;
};

// Total operator new calls made while any AllocationScope was active.
std::int64_t countedAllocations();

}  // namespace deltamap::testing_support
