#include "daemon/transport/lcm_transport.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <mutex>
#include <string>
#include <vector>

#include "tests/daemon/support/thread_allocation_counter.h"

namespace deltamap::daemon {
namespace {

// Waits (polling) until pred() holds or about 5 s passed; the result is what pred() says.
template <typename P>
bool eventually(P pred) {
  for (int i = 0; i < 500 && !pred(); ++i) usleep(10000);
  return pred();
}

struct Collector {
  std::mutex mutex;
  std::vector<std::string> channels;
  std::vector<std::vector<std::uint8_t>> payloads;
  static void onMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
    auto* self = static_cast<Collector*>(user);
    std::lock_guard<std::mutex> lock(self->mutex);
    self->channels.emplace_back(channel);
    const auto* p = static_cast<const std::uint8_t*>(rbuf->data);
    self->payloads.emplace_back(p, p + rbuf->data_size);
  }
  std::size_t count() {
    std::lock_guard<std::mutex> lock(mutex);
    return channels.size();
  }
};

TEST(LcmTransportTest, ReceivedMessagesReachTheLoopWithTheirChannel) {
  ::lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  auto t = LcmTransport::create(&lcm, {"DELTAMAP_TILES", "DELTAMAP_DIGEST"});
  ASSERT_TRUE(t.isOk()) << t.status().toString();
  const std::uint8_t a[3] = {1, 2, 3}, b[1] = {9}, c[2] = {7, 7};
  lcm.publish("DELTAMAP_TILES", a, 3);
  lcm.publish("OTHER_CHANNEL", c, 2);  // not subscribed: never reaches the loop
  lcm.publish("DELTAMAP_DIGEST", b, 1);
  ASSERT_TRUE(eventually([&] { return (*t)->pending() >= 2; }));
  InboundMessage m;
  ASSERT_TRUE((*t)->pop(&m));
  EXPECT_STREQ(m.channel, "DELTAMAP_TILES");
  ASSERT_EQ(m.size, 3);
  EXPECT_EQ(m.data[2], 3);
  ASSERT_TRUE((*t)->pop(&m));
  EXPECT_STREQ(m.channel, "DELTAMAP_DIGEST");
  EXPECT_EQ(m.size, 1);
  EXPECT_FALSE((*t)->pop(&m));
  EXPECT_EQ((*t)->stats().received, 2u);
}

TEST(LcmTransportTest, PublishesFromTheLcmThreadWithoutAllocatingOnTheLoop) {
  ::lcm::LCM lcm("memq://");
  Collector collector;
  lcm_subscribe(lcm.getUnderlyingLCM(), "DELTAMAP_R1_STATUS", &Collector::onMessage, &collector);
  auto t = LcmTransport::create(&lcm, {});
  ASSERT_TRUE(t.isOk());
  std::vector<std::uint8_t> big(kMaxOutboundBytes, 0x5a);
  std::int64_t allocations = 0;
  bool queued = false;
  InboundMessage m;
  {
    testing::ThreadAllocationScope scope;
    queued = (*t)->publish("DELTAMAP_R1_STATUS", big.data(), big.size());
    (*t)->pop(&m);
    allocations = scope.count();
  }
  EXPECT_TRUE(queued);
  EXPECT_EQ(allocations, 0);
  ASSERT_TRUE(eventually([&] { return collector.count() == 1; }));
  EXPECT_EQ(collector.payloads[0], big);
  EXPECT_EQ((*t)->stats().published, 1u);
}

TEST(LcmTransportTest, OversizedMessagesAreCountedNeverQueued) {
  ::lcm::LCM lcm("memq://");
  auto t = LcmTransport::create(&lcm, {"DELTAMAP_TILES"});
  ASSERT_TRUE(t.isOk());
  std::vector<std::uint8_t> huge(kMaxInboundBytes + 1, 1);
  lcm.publish("DELTAMAP_TILES", huge.data(), static_cast<unsigned>(huge.size()));
  ASSERT_TRUE(eventually([&] { return (*t)->stats().inbound_oversized == 1; }));
  EXPECT_EQ((*t)->pending(), 0u);
  std::vector<std::uint8_t> too_big_out(kMaxOutboundBytes + 1, 1);
  EXPECT_FALSE((*t)->publish("DELTAMAP_TILES", too_big_out.data(), too_big_out.size()));
  const std::string long_name(kChannelNameBytes, 'X');
  EXPECT_FALSE((*t)->publish(long_name.c_str(), huge.data(), 10));
  EXPECT_EQ((*t)->stats().outbound_oversized, 2u);
  EXPECT_FALSE(LcmTransport::create(&lcm, {long_name}).isOk());
}

TEST(LcmTransportTest, AFullQueueDropsAndCountsInsteadOfBlocking) {
  ::lcm::LCM lcm("memq://");
  auto t = LcmTransport::create(&lcm, {"DELTAMAP_TILES"});
  ASSERT_TRUE(t.isOk());
  const int sent = static_cast<int>(kInboundSlots) + 44;
  for (int i = 0; i < sent; ++i) {
    const std::uint8_t b[2] = {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)};
    lcm.publish("DELTAMAP_TILES", b, 2);
  }
  ASSERT_TRUE(
      eventually([&] { return (*t)->stats().received == static_cast<std::uint64_t>(sent); }));
  EXPECT_EQ((*t)->pending(), kInboundSlots);
  EXPECT_EQ((*t)->stats().inbound_dropped, 44u);
  InboundMessage m;
  ASSERT_TRUE((*t)->pop(&m));
  EXPECT_EQ(m.data[0], 0);  // the oldest kept, the newest dropped
}

}  // namespace
}  // namespace deltamap::daemon
