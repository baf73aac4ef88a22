#pragma once

// Counts heap allocations made while a counter is armed. Include from exactly one translation
// unit of a test binary: it replaces malloc / calloc / realloc / aligned allocation (glibc),
// so Eigen's and Ceres' allocations are seen as well as operator new's (which ends in malloc).
// Under AddressSanitizer only operator new is replaced (ASan owns malloc).

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace deltamap::core::testing {

inline std::atomic<bool> g_count_allocations{false};
inline std::atomic<long> g_allocations{0};

inline void noteAllocation() {
  if (g_count_allocations.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
}

// Arms the counter for its lifetime; allocations() says how many happened meanwhile.
class AllocationCounter {
 public:
  AllocationCounter() {
    g_allocations = 0;
    g_count_allocations = true;
  }
  ~AllocationCounter() { g_count_allocations = false; }
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  long allocations() const { return g_allocations.load(); }
};

}  // namespace deltamap::core::testing

#if defined(__SANITIZE_ADDRESS__)
#define DELTAMAP_ALLOC_COUNTER_NEW_ONLY 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define DELTAMAP_ALLOC_COUNTER_NEW_ONLY 1
#endif
#endif
#if defined(__SANITIZE_THREAD__)
#define DELTAMAP_ALLOC_COUNTER_NEW_ONLY 1
#endif

#ifdef DELTAMAP_ALLOC_COUNTER_NEW_ONLY
// GCC cannot see that these replacements pair malloc with free.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t size) {
  deltamap::core::testing::noteAllocation();
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#else
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);

void* malloc(std::size_t size) noexcept {
  deltamap::core::testing::noteAllocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  deltamap::core::testing::noteAllocation();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  deltamap::core::testing::noteAllocation();
  return __libc_realloc(p, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  deltamap::core::testing::noteAllocation();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  deltamap::core::testing::noteAllocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  deltamap::core::testing::noteAllocation();
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
#endif
