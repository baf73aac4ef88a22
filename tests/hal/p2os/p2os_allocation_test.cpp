// Steady-state paths allocate nothing (STYLE.md habit 6): the receive path (framing, SIP
// decode, odometry) and the driver's consumer-side API. Counts operator new on this thread.

#include <gtest/gtest.h>

#include <array>
#include <cstdlib>
#include <new>
#include <vector>

#include "hal/interfaces/clock.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_driver.h"
#include "hal/p2os/p2os_odometry.h"
#include "hal/p2os/p2os_stream_parser.h"
#include "tests/hal/p2os/fake_serial_port.h"

namespace {
thread_local long t_allocations = 0;
}  // namespace

void* operator new(std::size_t size) {
  ++t_allocations;
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace deltamap::hal::p2os {
namespace {

TEST(P2osAllocationTest, CounterSeesAllocations) {
  const long before = t_allocations;
  std::vector<int> v(10);
  EXPECT_EQ(t_allocations - before, 1);
  EXPECT_EQ(v.size(), 10u);
}

TEST(P2osAllocationTest, ReceivePathAllocatesNothing) {
  std::vector<std::uint8_t> stream;
  for (int i = 0; i < 50; ++i) {
    Sip sip;
    sip.type = kTypeSipMoving;
    sip.x_pos = static_cast<std::uint16_t>(i * 30);
    sip.sonar_count = static_cast<std::uint8_t>(i % 8);
    std::array<std::uint8_t, kMaxPacketBytes> buf{};
    std::size_t n = 0;
    ASSERT_EQ(buildSip(sip, buf.data(), buf.size(), &n), CodecStatus::kOk);
    stream.insert(stream.end(), buf.begin(), buf.begin() + static_cast<long>(n));
    stream.push_back(0x55);  // some garbage between packets
  }
  stream[40] ^= 0x01;  // and one bad checksum
  std::array<std::uint8_t, 2 * kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  OdometryIntegrator integrator(ConversionOptions::p3dxSh());
  core::Odometry odometry;
  int sips = 0;
  const long before = t_allocations;
  for (std::size_t pos = 0; pos < stream.size();) {
    pos += parser.append(stream.data() + pos, std::min<std::size_t>(17, stream.size() - pos));
    PacketView packet;
    while (parser.next(&packet)) {
      Sip sip;
      if (parseSip(packet.data, packet.size, &sip) == CodecStatus::kOk) {
        integrator.update(sip, &odometry);
        ++sips;
      }
    }
  }
  EXPECT_EQ(t_allocations - before, 0);
  EXPECT_EQ(sips, 49);
  EXPECT_EQ(parser.counters().checksum_errors, 1u);
}

TEST(P2osAllocationTest, DriverConsumerApiAllocatesNothing) {
  FakeSerialPort port;  // nobody answers: the driver is never started
  SteadyClock clock;
  P2osDriver driver(&port, &clock, P2osDriverOptions{});
  core::Odometry odometry;
  const long before = t_allocations;
  for (int i = 0; i < 100; ++i) {
    EXPECT_TRUE(driver.command(0.1 * i, 0.01 * i).isOk());
    EXPECT_EQ(driver.next(&odometry, 0).code(), core::StatusCode::kTimeout);
    const BaseStatus status = driver.status();
    const BaseStats stats = driver.stats();
    EXPECT_FALSE(status.connected);
    EXPECT_EQ(stats.packets, 0u);
  }
  EXPECT_TRUE(driver.stop().isOk());
  EXPECT_EQ(t_allocations - before, 0);
}

}  // namespace
}  // namespace deltamap::hal::p2os
