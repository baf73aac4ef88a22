#include "tests/daemon/support/thread_allocation_counter.h"

#include <cstdlib>
#include <new>

namespace {
thread_local int t_active = 0;
thread_local std::int64_t t_allocations = 0;
}  // namespace

void* operator new(std::size_t size) {
  if (t_active > 0) ++t_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace deltamap::daemon::testing {

ThreadAllocationScope::ThreadAllocationScope() : start_(t_allocations) { ++t_active; }
ThreadAllocationScope::~ThreadAllocationScope() { --t_active; }
std::int64_t ThreadAllocationScope::count() const { return t_allocations - start_; }

}  // namespace deltamap::daemon::testing
