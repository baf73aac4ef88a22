#include "tests/support/allocation_counter.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<int> g_active{0};
std::atomic<std::int64_t> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_active.load(std::memory_order_relaxed) > 0) g_allocations.fetch_add(1);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
// GCC 12 misreads the inlined malloc/free pair of a replaced operator new/delete as mismatched.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace deltamap::testing_support {

AllocationScope::AllocationScope() : start_(g_allocations.load()) { g_active.fetch_add(1); }
AllocationScope::~AllocationScope() { g_active.fetch_sub(1); }
std::int64_t AllocationScope::count() const { return g_allocations.load() - start_; }
std::int64_t countedAllocations() { return g_allocations.load(); }

}  // namespace deltamap::testing_support
