#include "tests/team/netns_team.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace deltamap::team {
namespace {

const std::string kProbe = std::string(DELTAMAP_BINARY_DIR) + "/tests/team_lcm_probe";

// A fresh folder for this test's logs (CTest runs tests in parallel).
// A fresh folder for one test's logs and outputs (CTest runs tests in parallel), removed when
// the test passed and kept for a look when it failed.
struct TestDir {
  explicit TestDir(const std::string& name)
      : path(::testing::TempDir() + "/" + name + "." + std::to_string(::getpid())) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TestDir() {
    if (!::testing::Test::HasFailure()) {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    } else {
      std::printf("logs and outputs kept in %s\n", path.c_str());
    }
  }
  std::string path;
};

// Waits (bounded, real time) until the process's log holds `text`.
bool logHas(const Process& p, const std::string& text, int timeout_ms = 20000) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  do {
    if (p.logTail(1 << 20).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  } while (std::chrono::steady_clock::now() < end);
  return false;
}

// The "received N bitmap" line of a finished probe.
std::string bitmapOf(const Process& p) {
  std::stringstream log(p.logTail(1 << 20));
  std::string word, count, bitmap;
  while (log >> word) {
    if (word == "received") log >> count >> bitmap;
  }
  return bitmap;
}

int ones(const std::string& bitmap) {
  int n = 0;
  for (char c : bitmap) n += c == '1' ? 1 : 0;
  return n;
}

// Whether the harness can run here; the tests skip (not fail) when it cannot.
#define DELTAMAP_REQUIRE_NETNS(test_name)                                                        \
  if (!insidePrivateNetns()) {                                                                   \
    const std::string missing = missingCapability();                                             \
    if (!missing.empty()) GTEST_SKIP() << "no network namespaces here: " << missing;             \
    ASSERT_EQ(runInPrivateNetns(test_name), 0) << "the run inside the namespace failed (above)"; \
    return;                                                                                      \
  }

// Robot 0 sends numbered datagrams on a team channel and on a simulator channel; robots 1 and 2
// drop 30 % and 50 % of team datagrams, the hub none. The counts must match binomial loss, the
// HAL channel must lose nothing, nft's counters must agree with what arrived, and the two
// receivers must lose independently (a shared lo would lose the same datagrams for everyone).
TEST(NetnsTeamTest, LossIsPerReceiverAndOnlyOnTeamChannels) {
  DELTAMAP_REQUIRE_NETNS("NetnsTeamTest.LossIsPerReceiverAndOnlyOnTeamChannels");
  const TestDir test_dir("netns_team_loss");
  const std::string& dir = test_dir.path;
  auto created = NetnsTeam::create(3, dir);
  ASSERT_TRUE(created.isOk()) << created.status().toString();
  NetnsTeam& team = **created;
  ASSERT_TRUE(team.setLoss(1, 30).isOk());
  ASSERT_TRUE(team.setLoss(2, 50).isOk());
  constexpr int kCount = 1000;
  const std::string n = std::to_string(kCount);
  struct Receiver {
    int ns;
    std::string channel;
    std::unique_ptr<Process> process;
  };
  std::vector<Receiver> receivers;
  for (int ns : {1, 2, -1}) {
    for (const char* channel : {"DELTAMAP_PROBE", "SIM_PROBE"}) {
      const std::string name = std::string("recv_") + channel + "_" + std::to_string(ns);
      auto p = team.spawn(ns, name, {kProbe, "recv", kLcmUrl, channel, n, "5000"});
      ASSERT_TRUE(p.isOk()) << p.status().toString();
      receivers.push_back({ns, channel, std::move(*p)});
    }
  }
  for (auto& r : receivers) ASSERT_TRUE(logHas(*r.process, "ready")) << r.process->logTail();
  for (const char* channel : {"DELTAMAP_PROBE", "SIM_PROBE"}) {
    auto sender = team.spawn(0, std::string("send_") + channel,
                             {kProbe, "send", kLcmUrl, channel, n, "1000"});
    ASSERT_TRUE(sender.isOk());
    int status = -1;
    ASSERT_TRUE((*sender)->wait(60000, &status));
    ASSERT_EQ(status, 0) << (*sender)->logTail();
  }
  std::string bitmap_1, bitmap_2;
  for (auto& r : receivers) {
    ASSERT_TRUE(r.process->wait(60000)) << r.process->name();
    const std::string bitmap = bitmapOf(*r.process);
    ASSERT_EQ(bitmap.size(), static_cast<std::size_t>(kCount)) << r.process->logTail();
    const int got = ones(bitmap);
    const bool team_channel = r.channel == "DELTAMAP_PROBE";
    const int loss = !team_channel || r.ns < 0 ? 0 : (r.ns == 1 ? 30 : 50);
    std::printf("[ figure ] namespace %d, %s: %d of %d arrived (rule: %d %% loss)\n", r.ns,
                r.channel.c_str(), got, kCount, loss);
    if (loss == 0) {
      EXPECT_EQ(got, kCount) << r.process->name();
    } else {
      // Binomial(1000, 1 - p): 6 standard deviations either side.
      const double mean = kCount * (100 - loss) / 100.0;
      const double sd = std::sqrt(kCount * loss / 100.0 * (100 - loss) / 100.0);
      EXPECT_NEAR(got, mean, 6 * sd) << r.process->name();
      auto counters = team.lossCounters(r.ns);
      ASSERT_TRUE(counters.isOk()) << counters.status().toString();
      EXPECT_EQ(counters->team_packets, static_cast<std::uint64_t>(kCount));
      EXPECT_EQ(counters->dropped, static_cast<std::uint64_t>(kCount - got));
      (r.ns == 1 ? bitmap_1 : bitmap_2) = bitmap;
    }
  }
  // Independent loss: P(both miss) = 0.3 * 0.5; a shared drop would make it 0.3.
  int both_missed = 0;
  for (int i = 0; i < kCount; ++i) both_missed += bitmap_1[i] == '0' && bitmap_2[i] == '0';
  const double sd = std::sqrt(kCount * 0.15 * 0.85);
  std::printf("[ figure ] lost by both receivers: %d of %d (independent: %.0f)\n", both_missed,
              kCount, kCount * 0.15);
  EXPECT_NEAR(both_missed, kCount * 0.15, 6 * sd);
  // Removing the rule restores the link.
  ASSERT_TRUE(team.setLoss(1, 0).isOk());
  auto r = team.run(1, {"nft", "list", "tables"});
  ASSERT_TRUE(r.isOk());
  EXPECT_EQ(r->find("deltamap_loss"), std::string::npos) << *r;
}

// A process in a robot's namespace survives a restart of another; kill -9 and respawn in the
// same namespace works (what the restart test of the daemons relies on).
TEST(NetnsTeamTest, ProcessesRestartInTheirNamespace) {
  DELTAMAP_REQUIRE_NETNS("NetnsTeamTest.ProcessesRestartInTheirNamespace");
  const TestDir test_dir("netns_team_restart");
  const std::string& dir = test_dir.path;
  auto created = NetnsTeam::create(2, dir);
  ASSERT_TRUE(created.isOk()) << created.status().toString();
  NetnsTeam& team = **created;
  auto address = team.run(1, {"ip", "-4", "-o", "addr", "show", "dev", "eth0"});
  ASSERT_TRUE(address.isOk());
  EXPECT_NE(address->find("10.77.0.2/24"), std::string::npos) << *address;
  for (int round = 0; round < 2; ++round) {
    auto receiver = team.spawn(1, "recv_" + std::to_string(round),
                               {kProbe, "recv", kLcmUrl, "DELTAMAP_X", "20", "5000"});
    ASSERT_TRUE(receiver.isOk());
    ASSERT_TRUE(logHas(**receiver, std::string("ready"), 20000));
    if (round == 0) {
      (*receiver)->signal(SIGKILL);
      ASSERT_TRUE((*receiver)->wait(10000));
      continue;
    }
    auto sender = team.spawn(0, "send", {kProbe, "send", kLcmUrl, "DELTAMAP_X", "20", "1000"});
    ASSERT_TRUE(sender.isOk());
    ASSERT_TRUE((*sender)->wait(30000));
    ASSERT_TRUE((*receiver)->wait(30000));
    EXPECT_EQ(ones(bitmapOf(**receiver)), 20) << (*receiver)->logTail();
  }
}

}  // namespace
}  // namespace deltamap::team
