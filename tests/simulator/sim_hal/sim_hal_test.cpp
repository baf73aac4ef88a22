#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <vector>

#include "simulator/sim_hal/sim_clock.h"
#include "simulator/sim_hal/sim_devices.h"
#include "simulator/sim_hal/sim_network.h"

namespace deltamap::sim {
namespace {

TEST(SimClockTest, NeverReadsWallTime) {
  SimClock clock(1000);
  EXPECT_EQ(clock.now(), 1000);
  // Real time passes; simulated time does not.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(clock.now(), 1000);
  // Sleeping for a simulated hour returns at once and does not advance time either.
  clock.sleepUntil(clock.now() + 3600LL * 1000000);
  EXPECT_EQ(clock.now(), 1000);
  EXPECT_EQ(clock.earlyWakeups(), 1u);
  clock.advanceTo(5000);
  EXPECT_EQ(clock.now(), 6000);
  clock.advanceTo(10);  // never backwards
  EXPECT_EQ(clock.simulationTime(), 5000);
  clock.sleepUntil(100);  // already past: not counted
  EXPECT_EQ(clock.earlyWakeups(), 1u);
}

TEST(SimLaserScannerTest, DeliversInOrderAndTimesOutWhenEmpty) {
  SimLaserScanner laser;
  core::Scan s;
  EXPECT_EQ(laser.next(&s, 100000).code(), core::StatusCode::kTimeout);
  for (int i = 0; i < 6; ++i) {
    core::Scan in;
    in.stamp_us = i;
    laser.deliver(in);
  }
  EXPECT_EQ(laser.dropped(), 2u);  // capacity 4
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(laser.next(&s, 0).isOk());
    EXPECT_EQ(s.stamp_us, i);
  }
  EXPECT_EQ(laser.stats().scans, 4u);
  EXPECT_EQ(laser.stats().timeouts, 1u);
}

TEST(SimMobileBaseTest, CarriesOdometryAndCommands) {
  SimMobileBase base;
  core::Odometry o;
  o.stamp_us = 42;
  o.pose.x_m = 1.5;
  base.deliver(o);
  core::Odometry out;
  ASSERT_TRUE(base.next(&out, 0).isOk());
  EXPECT_EQ(out.stamp_us, 42);
  EXPECT_EQ(out.pose.x_m, 1.5);
  EXPECT_FALSE(base.next(&out, 0).isOk());
  EXPECT_TRUE(base.command(0.4, -0.2).isOk());
  EXPECT_EQ(base.commandedV(), 0.4);
  EXPECT_EQ(base.commandedW(), -0.2);
  EXPECT_FALSE(base.command(std::nan(""), 0.0).isOk());
  EXPECT_EQ(base.commandedV(), 0.4);
  EXPECT_TRUE(base.stop().isOk());
  EXPECT_EQ(base.commandedV(), 0.0);
  hal::BaseStatus st;
  st.left_stall = true;
  base.setStatus(st);
  EXPECT_TRUE(base.status().left_stall);
}

TEST(SimNetworkTest, DeliversAfterLatencyInSendOrder) {
  SimNetworkOptions o;
  o.default_link.latency_s = 0.010;
  o.default_link.jitter_s = 0.0;
  SimNetwork net(o, 3, 1);
  const std::uint8_t a[] = {1, 2, 3};
  const std::uint8_t b[] = {9};
  ASSERT_TRUE(net.send(0, 1, a, sizeof(a), 1000));
  ASSERT_TRUE(net.send(2, 1, b, sizeof(b), 1000));
  std::vector<NetworkMessage> got;
  net.receive(1, 10999, &got);
  EXPECT_TRUE(got.empty());
  net.receive(1, 11000, &got);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].from, 0);
  EXPECT_EQ(got[0].bytes, std::vector<std::uint8_t>({1, 2, 3}));
  EXPECT_EQ(got[1].from, 2);
  EXPECT_EQ(net.broadcast(0, b, 1, 20000), 2);
  net.receive(0, 1000000, &got);
  EXPECT_TRUE(got.empty());  // no copy to the sender
  EXPECT_EQ(net.pending(2), 1u);
  EXPECT_FALSE(net.send(0, 7, b, 1, 0));  // unknown robot
}

// Multicast with channels: every other robot gets a copy with the channel it was published
// on; each copy meets its own link's loss; a link never reorders, even with jitter.
TEST(SimNetworkTest, CarriesChannelsAndNeverReordersALink) {
  SimNetworkOptions o;
  o.default_link.latency_s = 0.005;
  o.default_link.jitter_s = 0.004;
  SimNetwork net(o, 3, 2);
  for (int i = 0; i < 200; ++i) {
    const std::uint8_t seq[] = {static_cast<std::uint8_t>(i)};
    EXPECT_EQ(net.broadcast(1, i % 2 == 0 ? "DELTAMAP_TILES" : "DELTAMAP_DIGEST", seq, 1, 1000), 2);
  }
  for (int to : {0, 2}) {
    std::vector<NetworkMessage> got;
    net.receive(to, 1000000, &got);
    ASSERT_EQ(got.size(), 200u);
    for (int i = 0; i < 200; ++i) {
      EXPECT_EQ(got[static_cast<std::size_t>(i)].bytes[0], i);  // send order
      EXPECT_EQ(got[static_cast<std::size_t>(i)].channel,
                i % 2 == 0 ? "DELTAMAP_TILES" : "DELTAMAP_DIGEST");
      EXPECT_EQ(got[static_cast<std::size_t>(i)].from, 1);
    }
  }
  const std::uint8_t x[] = {0};
  ASSERT_TRUE(net.send(0, 1, x, 1, 2000000));
  std::vector<NetworkMessage> got;
  net.receive(1, 3000000, &got);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].channel, "");  // opaque bytes
  // Half the copies lost on every link: about half arrive at each robot, not the same ones.
  LinkOptions lossy = o.default_link;
  lossy.loss_probability = 0.5;
  SimNetwork half(o, 3, 3);
  half.setLink(0, 1, lossy);
  half.setLink(0, 2, lossy);
  for (int i = 0; i < 400; ++i) {
    const std::uint8_t seq[] = {static_cast<std::uint8_t>(i % 256)};
    half.broadcast(0, "DELTAMAP_TILES", seq, 1, i);
  }
  std::vector<NetworkMessage> at1, at2;
  half.receive(1, 10000000, &at1);
  half.receive(2, 10000000, &at2);
  EXPECT_GT(at1.size(), 150u);
  EXPECT_LT(at1.size(), 250u);
  EXPECT_GT(at2.size(), 150u);
  EXPECT_LT(at2.size(), 250u);
}

TEST(SimNetworkTest, LossIsSeededAndPerLink) {
  SimNetworkOptions o;
  o.default_link.loss_probability = 0.3;
  auto run = [&](std::uint64_t seed) {
    SimNetwork net(o, 2, seed);
    LinkOptions perfect;
    perfect.loss_probability = 0.0;
    net.setLink(1, 0, perfect);
    std::vector<int> delivered;
    const std::uint8_t x = 0;
    int reverse_ok = 0;
    for (int i = 0; i < 1000; ++i) {
      delivered.push_back(net.send(0, 1, &x, 1, i) ? 1 : 0);
      reverse_ok += net.send(1, 0, &x, 1, i) ? 1 : 0;
    }
    EXPECT_EQ(reverse_ok, 1000);
    return delivered;
  };
  const auto a = run(5), b = run(5), c = run(6);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  int n = 0;
  for (int v : a) n += v;
  EXPECT_GT(n, 620);
  EXPECT_LT(n, 780);
}

TEST(SimNetworkTest, RefusesOversizeMessagesAndBadOptions) {
  SimNetworkOptions o;
  o.max_message_bytes = 4;
  SimNetwork net(o, 2, 1);
  const std::uint8_t big[8] = {};
  EXPECT_FALSE(net.send(0, 1, big, sizeof(big), 0));
  EXPECT_EQ(net.stats().overflowed, 1u);
  LinkOptions bad;
  bad.loss_probability = 1.5;
  EXPECT_FALSE(bad.validate().isOk());
}

}  // namespace
}  // namespace deltamap::sim
