// Proves the LMS200 driver's steady state (stream parsing, decoding, scan delivery) and the
// emulator's streaming allocate nothing (STYLE.md habit 6).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "hal/interfaces/clock.h"
#include "hal/lms200/lms200_driver.h"
#include "hal/serial/termios_port.h"
#include "simulator/devices/lms200_emulator.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// The replacement operators below pair malloc/free by design; GCC cannot see that when it
// inlines them.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace deltamap {
namespace {

TEST(Lms200AllocationTest, StreamingAllocatesNothing) {
  hal::SteadyClock clock;
  sim::RoomRangeSource scene(6.0, 2.0, 3.0, 4.0);
  auto emulator = sim::Lms200Emulator::create(&clock, &scene, {});
  ASSERT_TRUE(emulator.isOk());
  (*emulator)->start();
  auto port = hal::TermiosSerialPort::open((*emulator)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  hal::Lms200Options options;
  options.baud = 500000;
  options.resolution_cdeg = 50;
  options.baud_settle_us = 20000;
  options.reply_timeout_us = 250000;
  auto driver = hal::Lms200Driver::create(port->get(), &clock, options);
  ASSERT_TRUE(driver.isOk());
  ASSERT_TRUE((*driver)->start().isOk());
  core::Scan scan;
  int warm = 0;
  for (int i = 0; i < 200 && warm < 5; ++i) {
    if ((*driver)->next(&scan, 100000).isOk()) ++warm;
  }
  ASSERT_EQ(warm, 5);
  const long before = g_allocations.load();
  int scans = 0;
  for (int i = 0; i < 400 && scans < 30; ++i) {
    if ((*driver)->next(&scan, 100000).isOk()) ++scans;
  }
  const long after = g_allocations.load();
  EXPECT_EQ(scans, 30);
  EXPECT_EQ(after - before, 0) << "allocations while streaming";
  EXPECT_EQ((*driver)->stats().reinitialisations, 0u);
}

}  // namespace
}  // namespace deltamap
