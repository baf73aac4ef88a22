#include "daemon/rt_loop/rt_loop.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "daemon/rt_loop/map_exchange_endpoint.h"
#include "hal/lcm/auction_codec.h"
#include "hal/lcm/checked_decode.h"
#include "tests/daemon/support/fake_world.h"
#include "tests/daemon/support/temp_folder.h"
#include "tests/daemon/support/thread_allocation_counter.h"

namespace deltamap::daemon {
namespace {

using testing::FakeHall;
using testing::FakeWorld;
using testing::FakeWorldOptions;

// Copies of the generated constants (lcm-gen declares them without out-of-line definitions,
// so gtest's by-reference comparisons cannot take them directly).
constexpr std::int8_t kModeMonitoring = deltamap::robot_status_t::MODE_MONITORING;
constexpr std::int8_t kModeFault = deltamap::robot_status_t::MODE_FAULT;
constexpr std::int8_t kModeLost = deltamap::robot_status_t::MODE_LOST;
constexpr std::int8_t kTrackingOk = deltamap::pose_t::TRACKING_OK;
constexpr std::int16_t kMaxCounters = deltamap::robot_status_t::MAX_COUNTERS;

template <typename P>
bool eventually(P pred, int timeout_s = 5) {
  for (int i = 0; i < timeout_s * 100 && !pred(); ++i) usleep(10000);
  return pred();
}

// Messages of one channel, decoded on the LCM thread.
template <typename T>
struct Listener {
  std::mutex mutex;
  std::vector<T> messages;
  std::uint64_t refused = 0;
  static void onMessage(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* self = static_cast<Listener*>(user);
    T m;
    const core::Status s = hal::checkedDecode(rbuf->data, rbuf->data_size, &m);
    std::lock_guard<std::mutex> lock(self->mutex);
    if (s.isOk()) {
      self->messages.push_back(m);
    } else {
      ++self->refused;
    }
  }
  std::size_t count() {
    std::lock_guard<std::mutex> lock(mutex);
    return messages.size();
  }
  T last() {
    std::lock_guard<std::mutex> lock(mutex);
    return messages.back();
  }
};

core::DeltaMapperOptions mapperOptions() {
  core::DeltaMapperOptions o;
  o.time_map.forgetting_time_s = 300.0;
  return o;
}

// One robot in the fake hall with the daemon's loop around it.
class LoopRig {
 public:
  explicit LoopRig(const FakeWorldOptions& world_options, bool add_container = false,
                   bool with_worker = true)
      : world_(&hall_, world_options) {
    prior_ = std::make_unique<core::OccupancyGrid>(hall_.grid());
    if (add_container) hall_.fill(9.4, 11.0, 10.6, 12.2, true);  // the world changed
    auto mapper = core::DeltaMapper::create(mapperOptions(), *prior_);
    EXPECT_TRUE(mapper.isOk());
    mapper_ = std::move(*mapper);
    if (with_worker) worker_ = std::make_unique<DeltaMappingWorker>(mapper_->createJob(), runner_);
    options_.robot_id = 3;
    options_.start.T_map_robot = world_options.start;
    options_.motion.wander.scan_period_s = world_options.scan_period_s;
  }
  // Builds the loop (after the test adjusted options_ / transport / snapshots).
  void build() {
    RtLoopParts parts;
    parts.laser = world_.laser();
    parts.base = world_.base();
    parts.clock = &world_;
    parts.mapper = mapper_.get();
    parts.worker = worker_.get();
    parts.transport = transport_.get();
    parts.exchange = exchange_;
    parts.snapshots = snapshots_.get();
    parts.heartbeat = &heartbeat_;
    parts.log = &log_;
    auto loop = RtLoop::create(options_, parts);
    ASSERT_TRUE(loop.isOk()) << loop.status().toString();
    loop_ = std::move(*loop);
  }
  void cycles(int n) {
    for (int i = 0; i < n; ++i) loop_->runOnce();
  }
  // Drops the log lines (tests read them when they care).
  std::vector<std::string> logLines() {
    std::vector<std::string> lines;
    LogLine line;
    while (log_.pop(&line)) lines.emplace_back(line.text);
    return lines;
  }

  FakeHall hall_;
  FakeWorld world_;
  std::unique_ptr<core::OccupancyGrid> prior_;
  std::unique_ptr<core::DeltaMapper> mapper_;
  DeltaMappingWorker::Runner runner_;
  std::unique_ptr<DeltaMappingWorker> worker_;
  std::unique_ptr<::lcm::LCM> lcm_;
  std::unique_ptr<LcmTransport> transport_;
  std::unique_ptr<SnapshotStore> store_;
  std::unique_ptr<SnapshotWriter> snapshots_;
  ExchangeEndpoint* exchange_ = nullptr;
  LoopHeartbeat heartbeat_;
  LogRing log_;
  RtLoopOptions options_;
  std::unique_ptr<RtLoop> loop_;
};

TEST(RtLoopTest, PublishesPoseAt10HzAndStatusAt1HzOverMemq) {
  FakeWorldOptions wo;
  wo.scan_period_s = 1.0 / 37.5;  // LMS200 at 0.5 degree: 37.5 scans a second
  LoopRig rig(wo);
  rig.lcm_ = std::make_unique<::lcm::LCM>("memq://");
  Listener<deltamap::pose_t> poses;
  Listener<deltamap::robot_status_t> statuses;
  lcm_subscribe(rig.lcm_->getUnderlyingLCM(), "DELTAMAP_R3_POSE", &decltype(poses)::onMessage,
                &poses);
  lcm_subscribe(rig.lcm_->getUnderlyingLCM(), "DELTAMAP_R3_STATUS", &decltype(statuses)::onMessage,
                &statuses);
  auto transport = LcmTransport::create(rig.lcm_.get(), {});
  ASSERT_TRUE(transport.isOk());
  rig.transport_ = std::move(*transport);
  rig.build();
  const int cycles = 375;  // 10 s of robot time
  rig.cycles(cycles);
  ASSERT_TRUE(eventually([&] { return rig.transport_->stats().published >= 105; }))
      << rig.transport_->stats().published << " published, "
      << rig.transport_->stats().outbound_dropped << " dropped, "
      << rig.loop_->counters().publish_refused << " refused, "
      << rig.loop_->counters().poses_published << " poses";
  rig.transport_->stop();
  EXPECT_EQ(poses.refused + statuses.refused, 0u);
  // 10 Hz over 10 s (the first pose at the first scan): 100 or 101.
  EXPECT_GE(poses.count(), 100u);
  EXPECT_LE(poses.count(), 101u);
  EXPECT_GE(statuses.count(), 10u);
  EXPECT_LE(statuses.count(), 11u);
  const deltamap::pose_t p = poses.last();
  EXPECT_EQ(p.header.sender_id, 3);
  EXPECT_EQ(p.tracking_state, kTrackingOk);
  const core::Pose2 truth = rig.world_.truth();
  EXPECT_LT(std::hypot(p.x_m - truth.x_m, p.y_m - truth.y_m), 0.3);
  const deltamap::robot_status_t s = statuses.last();
  EXPECT_EQ(s.mode, kModeMonitoring);
  EXPECT_GT(s.counter_count, 30);
  EXPECT_LE(s.counter_count, kMaxCounters);
  auto counter = [&](const std::string& name) -> std::int64_t {
    for (int i = 0; i < s.counter_count; ++i) {
      if (s.counter_name[i] == name) return s.counter_value[i];
    }
    ADD_FAILURE() << "no counter " << name;
    return -1;
  };
  EXPECT_GE(counter("scans"), 330);  // the status of the 9th / 10th second
  EXPECT_GT(counter("motion.commands"), 300);
  EXPECT_EQ(counter("laser.faults"), 0);
  EXPECT_EQ(counter("gauge.store_capacity"), rig.mapper_->store().capacity());
  EXPECT_GE(counter("gauge.match_quality_permille"), 500);
}

TEST(RtLoopTest, DrivesTheWanderPolicyAndStopsTheBaseWhenTrackingIsLost) {
  LoopRig rig(FakeWorldOptions{});
  rig.build();
  rig.cycles(300);  // 30 s
  EXPECT_TRUE(rig.loop_->driving());
  EXPECT_GT(rig.world_.travelled(), 3.0);
  EXPECT_EQ(rig.loop_->mode(), kModeMonitoring);
  EXPECT_GT(rig.world_.takeMovingCommands(), 250u);
  // Kidnapped: carried 4 m away and turned, odometry saw nothing.
  const core::Pose2 t = rig.world_.truth();
  rig.world_.teleport(
      {t.x_m > 10 ? t.x_m - 4.0 : t.x_m + 4.0, t.y_m > 10 ? 7.5 : 12.0, t.theta_rad + 1.6});
  int lost_after = -1;
  for (int i = 0; i < 200 && lost_after < 0; ++i) {
    rig.cycles(1);
    if (rig.loop_->mode() == kModeLost) lost_after = i;
  }
  ASSERT_GE(lost_after, 0) << "the tracker never reported itself lost";
  rig.world_.takeMovingCommands();
  // While lost (until it relocalises, if it does) the base only gets stops.
  int lost_cycles = 0;
  for (int i = 0; i < 15 && rig.loop_->mode() == kModeLost; ++i) {
    rig.cycles(1);
    ++lost_cycles;
  }
  ASSERT_GT(lost_cycles, 0);
  double v = 1, w = 1;
  rig.world_.lastCommand(&v, &w);
  EXPECT_EQ(rig.world_.takeMovingCommands(), 0u);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(w, 0.0);
  EXPECT_FALSE(rig.loop_->driving());
  EXPECT_EQ(rig.loop_->counters().stops_lost, 1u);
}

TEST(RtLoopTest, AStallThatLastsKeepsTheEscapeGoingUntilTheBaseIsFree) {
  LoopRig rig(FakeWorldOptions{});
  rig.build();
  rig.cycles(100);  // 10 s
  ASSERT_TRUE(rig.loop_->driving());
  ASSERT_EQ(rig.loop_->mode(), kModeMonitoring);
  const double turn_w = rig.options_.motion.wander.turn_w_radps;
  rig.world_.jamBase(true);
  rig.cycles(20);  // 2 s: longer than one escape (1 s)
  // Still jammed: every command is an escape (back off or creep at 0.15 m/s while turning), not
  // the wander pushing on into whatever holds the base.
  int escapes = 0, others = 0;
  for (int i = 0; i < 30; ++i) {
    rig.cycles(1);
    double v = 0, w = 0;
    rig.world_.lastCommand(&v, &w);
    if (std::abs(std::abs(v) - 0.15) < 1e-9 && std::abs(std::abs(w) - turn_w) < 1e-9) {
      ++escapes;
    } else {
      ++others;
    }
  }
  EXPECT_EQ(others, 0) << escapes << " escape commands";
  const double travelled = rig.world_.travelled();
  rig.world_.jamBase(false);
  rig.cycles(50);
  EXPECT_GT(rig.world_.travelled(), travelled + 0.5);
  EXPECT_EQ(rig.loop_->counters().stalls, 1u);  // one stall, however long
}

TEST(RtLoopTest, PulledLaserCableStopsTheBaseReportsFaultAndResumes) {
  LoopRig rig(FakeWorldOptions{});
  rig.build();
  rig.cycles(50);
  ASSERT_TRUE(rig.loop_->driving());
  rig.world_.unplugLaser(true);
  rig.cycles(1);
  EXPECT_TRUE(rig.loop_->laserFault());
  EXPECT_EQ(rig.loop_->mode(), kModeFault);
  EXPECT_FALSE(rig.loop_->driving());
  rig.world_.takeMovingCommands();
  rig.cycles(30);  // 3 s unplugged
  double v = 1, w = 1;
  rig.world_.lastCommand(&v, &w);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(rig.world_.takeMovingCommands(), 0u);
  EXPECT_EQ(rig.loop_->counters().laser_faults, 1u);
  EXPECT_EQ(rig.loop_->counters().laser_unavailable, 31u);
  rig.world_.unplugLaser(false);
  rig.cycles(20);
  EXPECT_FALSE(rig.loop_->laserFault());
  EXPECT_EQ(rig.loop_->mode(), kModeMonitoring);
  EXPECT_TRUE(rig.loop_->driving());
  EXPECT_GT(rig.world_.takeMovingCommands(), 10u);
  bool logged = false;
  for (const std::string& line : rig.logLines()) {
    if (line.find("FAULT: laser unavailable") != std::string::npos) logged = true;
  }
  EXPECT_TRUE(logged);
}

TEST(RtLoopTest, SilentLaserFaultsOnlyAfterTheConfiguredWait) {
  LoopRig rig(FakeWorldOptions{});
  rig.options_.loop.scan_wait_ms = 100;
  rig.options_.loop.laser_fault_after_ms = 500;
  rig.build();
  rig.cycles(20);
  rig.world_.muteLaser(true);
  rig.cycles(4);  // 400 ms of waiting
  EXPECT_FALSE(rig.loop_->laserFault());
  rig.cycles(1);  // 500 ms
  EXPECT_TRUE(rig.loop_->laserFault());
  EXPECT_FALSE(rig.loop_->driving());
  rig.world_.muteLaser(false);
  rig.cycles(1);
  EXPECT_FALSE(rig.loop_->laserFault());
}

TEST(RtLoopTest, SilentBaseFaultsAndStopsCommands) {
  LoopRig rig(FakeWorldOptions{});
  rig.options_.loop.base_fault_after_ms = 1000;
  rig.build();
  rig.cycles(20);
  rig.world_.muteBase(true);
  rig.cycles(9);
  EXPECT_FALSE(rig.loop_->baseFault());
  rig.cycles(3);
  EXPECT_TRUE(rig.loop_->baseFault());
  EXPECT_EQ(rig.loop_->mode(), kModeFault);
  rig.world_.takeMovingCommands();
  rig.cycles(5);
  EXPECT_EQ(rig.world_.takeMovingCommands(), 0u);
  rig.world_.muteBase(false);
  rig.cycles(3);
  EXPECT_FALSE(rig.loop_->baseFault());
  EXPECT_GT(rig.world_.takeMovingCommands(), 0u);
}

TEST(RtLoopTest, ScansOlderThanTheDeadlineStopTheBase) {
  FakeWorldOptions wo;
  LoopRig rig(wo);
  rig.build();
  rig.cycles(30);
  ASSERT_TRUE(rig.loop_->driving());
  rig.world_.setScanLatency(400000);  // 400 ms > max_scan_age_ms 300
  rig.world_.takeMovingCommands();
  rig.cycles(10);
  EXPECT_FALSE(rig.loop_->driving());
  EXPECT_EQ(rig.world_.takeMovingCommands(), 0u);
  EXPECT_GE(rig.loop_->counters().stale_scans, 9u);
  rig.world_.setScanLatency(0);
  rig.cycles(5);
  EXPECT_TRUE(rig.loop_->driving());
}

TEST(RtLoopTest, MotionDisabledNeverCommandsTheBase) {
  LoopRig rig(FakeWorldOptions{});
  rig.options_.motion.enabled = false;
  rig.build();
  rig.cycles(50);
  EXPECT_EQ(rig.world_.commands(), 0u);
  EXPECT_EQ(rig.loop_->mode(), kModeMonitoring);
}

// Runs the loop until the mapper hands a job to the worker (scripted drive past a container
// the prior map lacks); false after max_cycles.
bool cyclesUntilJobSubmitted(LoopRig* rig, int max_cycles) {
  for (int i = 0; i < max_cycles; ++i) {
    rig->cycles(1);
    if (rig->loop_->counters().jobs_submitted > 0) return true;
  }
  return false;
}

TEST(RtLoopTest, ASlowJobNeverDelaysAScan) {
  FakeWorldOptions wo;
  wo.scripted = true;
  wo.start = {3.0, 10.0, 0.0};
  std::atomic<bool> release{false};
  std::atomic<bool> running{false};
  LoopRig rig(wo, /*add_container=*/true);
  // The rig's worker was made with the default runner; replace it with one that blocks.
  rig.worker_ = std::make_unique<DeltaMappingWorker>(rig.mapper_->createJob(),
                                                     [&](core::LocalDeltaMappingJob* job) {
                                                       running.store(true);
                                                       while (!release.load()) usleep(1000);
                                                       job->run();
                                                     });
  rig.build();
  ASSERT_TRUE(cyclesUntilJobSubmitted(&rig, 1200)) << "no Δ-mapping job within 2 minutes";
  ASSERT_TRUE(eventually([&] { return running.load(); }));
  // The job is stuck; 600 cycles (a minute of robot time) all process their scan.
  const std::uint64_t scans_before = rig.loop_->counters().scans;
  rig.cycles(600);
  EXPECT_EQ(rig.loop_->counters().scans - scans_before, 600u);
  EXPECT_TRUE(rig.worker_->busy());
  EXPECT_EQ(rig.loop_->counters().jobs_applied, 0u);
  EXPECT_EQ(rig.loop_->counters().jobs_submitted, 1u);  // no second job while one runs
  release.store(true);
  // The released job runs now: minutes under TSan on a loaded machine, so a generous bound.
  ASSERT_TRUE(eventually([&] { return rig.worker_->finished() || !rig.worker_->busy(); },
                         /*timeout_s=*/120));
  rig.cycles(1);
  EXPECT_EQ(rig.loop_->counters().jobs_applied, 1u);
  EXPECT_NE(rig.loop_->lastJob().verdict, 0);
}

// Minutes of robot time with everything the daemon runs on the loop thread: scans, odometry,
// commands, Δ-mapping jobs handed to the worker and applied, pose and status over LCM
// (memq), periodic snapshots. After a minute of warm-up, the loop thread allocates nothing.
TEST(RtLoopTest, SteadyStateAllocatesNothingOverMinutesOfRunning) {
  testing::TempFolder dir("rt_loop_alloc");
  FakeWorldOptions wo;
  wo.scripted = true;
  wo.start = {3.0, 10.0, 0.0};
  LoopRig rig(wo, /*add_container=*/true);
  rig.lcm_ = std::make_unique<::lcm::LCM>("memq://");
  auto transport = LcmTransport::create(rig.lcm_.get(), {"DELTAMAP_TILES"});
  ASSERT_TRUE(transport.isOk());
  rig.transport_ = std::move(*transport);
  auto store = SnapshotStore::open(dir.path(), 2);
  ASSERT_TRUE(store.isOk());
  rig.store_ = std::move(*store);
  rig.snapshots_ = std::make_unique<SnapshotWriter>(rig.store_.get(), rig.prior_->geometry(), 3);
  rig.options_.snapshot_period_s = 30.0;
  rig.build();
  rig.cycles(600);  // one minute: first job, first snapshot, buffers warm
  const RtLoopCounters before = rig.loop_->counters();
  std::int64_t allocations = 0;
  {
    testing::ThreadAllocationScope scope;
    // Five minutes; the world changes twice more (the forklift takes the container away,
    // then puts one on the other side of the aisle), so jobs run inside the window too.
    rig.cycles(200);
    rig.hall_.fill(9.4, 11.0, 10.6, 12.2, false);
    rig.cycles(1000);
    rig.hall_.fill(9.4, 7.8, 10.6, 9.0, true);
    rig.cycles(1800);
    allocations = scope.count();
  }
  const RtLoopCounters& after = rig.loop_->counters();
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(after.scans - before.scans, 3000u);
  EXPECT_GE(after.jobs_applied - before.jobs_applied, 1u) << "no job in the counted window";
  EXPECT_GE(after.snapshots_captured - before.snapshots_captured, 9u);
  EXPECT_GE(after.statuses_published - before.statuses_published, 299u);
  EXPECT_EQ(after.publish_refused, 0u);
  std::printf(
      "5 min of robot time: %llu jobs applied, %llu snapshots, %llu statuses, %lld "
      "allocations on the loop thread\n",
      static_cast<unsigned long long>(after.jobs_applied - before.jobs_applied),
      static_cast<unsigned long long>(after.snapshots_captured - before.snapshots_captured),
      static_cast<unsigned long long>(after.statuses_published - before.statuses_published),
      static_cast<long long>(allocations));
}

// Two robots' map exchanges joined directly, both loops on this thread: each poll() hands the
// peer what its exchange queued (a fixed ring: the bridge allocates nothing either).
class BridgedExchange final : public ExchangeEndpoint {
 public:
  explicit BridgedExchange(std::unique_ptr<MapExchange> exchange) : inner_(std::move(exchange)) {}
  void connect(BridgedExchange* peer) { peer_ = peer; }
  std::vector<std::string> channels() const override { return inner_.channels(); }
  void onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us, core::DeltaMapper* mapper) override {
    inner_.onMessage(channel, data, size, now_us, mapper);
  }
  void afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us) override {
    inner_.afterMapChange(mapper, now_us);
    forward();
  }
  void poll(core::DeltaMapper* mapper, core::TimestampUs now_us) override {
    while (count_ > 0) {
      const Slot& m = inbox_[head_];
      inner_.onMessage(m.channel, m.data, m.size, now_us, mapper);
      head_ = (head_ + 1) % inbox_.size();
      --count_;
    }
    inner_.poll(mapper, now_us);
    forward();
  }
  int drainTo(LcmTransport*) override { return 0; }
  void forEachCounter(CounterVisitor visit, void* context) const override {
    inner_.forEachCounter(visit, context);
  }
  const ExchangeCounters& counters() const { return inner_.exchange().counters(); }
  std::uint64_t dropped() const { return dropped_; }

 private:
  struct Slot {
    char channel[32];
    std::size_t size;
    std::uint8_t data[1500];
  };
  void forward() {
    OutgoingMessage m;
    while (inner_.mutableExchange().pop(&m)) {
      if (peer_ == nullptr) continue;
      if (peer_->count_ == peer_->inbox_.size() || m.size > sizeof(Slot::data)) {
        ++dropped_;
        continue;
      }
      Slot& slot = peer_->inbox_[(peer_->head_ + peer_->count_) % peer_->inbox_.size()];
      std::snprintf(slot.channel, sizeof(slot.channel), "%s", m.channel_name);
      slot.size = m.size;
      std::memcpy(slot.data, m.data, m.size);
      ++peer_->count_;
    }
  }
  MapExchangeEndpoint inner_;
  BridgedExchange* peer_ = nullptr;
  std::array<Slot, 256> inbox_{};
  std::size_t head_ = 0, count_ = 0;
  std::uint64_t dropped_ = 0;
};

std::unique_ptr<BridgedExchange> bridgedExchange(int robot_id, const core::DeltaMapper& mapper) {
  MapExchangeOptions o;
  o.robot_id = robot_id;
  auto exchange = MapExchange::create(o, mapper);
  EXPECT_TRUE(exchange.isOk()) << exchange.status().toString();
  return std::make_unique<BridgedExchange>(std::move(*exchange));
}

// Two robots with the map exchange on the loop thread: robot 3 drives past the changes and
// dispatches its Δ-maps, robot 4 stands elsewhere and merges them. After a minute, five more
// minutes in which the forklift moves containers twice: jobs, dispatches, digests, merges of
// peer tiles, and no allocation on the loop thread.
TEST(RtLoopTest, TwoRobotsExchangingTilesAllocateNothingOnTheLoopThread) {
  FakeWorldOptions wa;
  wa.scripted = true;
  wa.start = {3.0, 10.0, 0.0};
  LoopRig a(wa, /*add_container=*/true);
  FakeWorldOptions wb;
  wb.start = {10.0, 3.0, 0.0};
  LoopRig b(wb, /*add_container=*/true);
  b.options_.robot_id = 4;
  b.options_.motion.enabled = false;
  auto xa = bridgedExchange(3, *a.mapper_);
  auto xb = bridgedExchange(4, *b.mapper_);
  xa->connect(xb.get());
  xb->connect(xa.get());
  a.exchange_ = xa.get();
  b.exchange_ = xb.get();
  a.build();
  b.build();
  auto both = [&](int n) {
    for (int i = 0; i < n; ++i) {
      a.cycles(1);
      b.cycles(1);
    }
  };
  both(600);
  const std::uint64_t received_before = xb->counters().tiles_received;
  const std::uint64_t applied_before = a.loop_->counters().jobs_applied;
  std::int64_t allocations = 0;
  {
    testing::ThreadAllocationScope scope;
    both(200);
    a.hall_.fill(9.4, 11.0, 10.6, 12.2, false);
    b.hall_.fill(9.4, 11.0, 10.6, 12.2, false);
    both(1000);
    a.hall_.fill(9.4, 7.8, 10.6, 9.0, true);
    b.hall_.fill(9.4, 7.8, 10.6, 9.0, true);
    both(1800);
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GE(a.loop_->counters().jobs_applied - applied_before, 1u);
  EXPECT_GT(xa->counters().dispatches, 0u);
  EXPECT_GT(xb->counters().tiles_received - received_before, 0u);
  EXPECT_GT(xb->counters().cells_changed, 0u);
  EXPECT_EQ(xa->dropped() + xb->dropped(), 0u);
  std::printf(
      "two robots, 5 min: robot 3 applied %llu jobs, %llu dispatches; robot 4 received "
      "%llu tiles (%llu cells changed); %lld allocations on the loop thread\n",
      static_cast<unsigned long long>(a.loop_->counters().jobs_applied - applied_before),
      static_cast<unsigned long long>(xa->counters().dispatches),
      static_cast<unsigned long long>(xb->counters().tiles_received - received_before),
      static_cast<unsigned long long>(xb->counters().cells_changed),
      static_cast<long long>(allocations));
}

// The sender of a decoded auction message (the header's sender_id).
int auctionSender(const core::AuctionMessage& m) {
  switch (m.type) {
    case core::AuctionMessageType::kCall:
      return m.call.auctioneer_id;
    case core::AuctionMessageType::kBid:
      return m.bid.bidder_id;
    case core::AuctionMessageType::kAward:
      return m.award.auctioneer_id;
    case core::AuctionMessageType::kAck:
      return m.ack.sender_id;
    case core::AuctionMessageType::kGoalStatus:
      return m.status.robot_id;
  }
  return -1;
}

// Joins robots' memq LCM instances for the auction channels, as one multicast group would:
// what robot k's loop publishes on its own instance is copied (on that instance's LCM thread)
// into a queue, and pump() republishes it on every other robot's instance from the test's
// thread (republished copies are recognised by their sender and not queued again). Optionally
// drops a share of the copies (seeded), as a lossy network. Add every instance before any
// transport starts handling.
class AuctionBridge {
 public:
  struct Port {
    AuctionBridge* bridge;
    int robot_id;
    ::lcm::LCM* lcm;
  };
  AuctionBridge(double drop_share, std::uint32_t seed) : drop_share_(drop_share), rng_(seed) {}
  void add(int robot_id, ::lcm::LCM* lcm) {
    ports_.push_back(std::make_unique<Port>(Port{this, robot_id, lcm}));
    lcm_subscribe(lcm->getUnderlyingLCM(), "DELTAMAP_(AUCTION|BID|AWARD|AWARD_ACK|R[0-9]+_GOAL)",
                  &AuctionBridge::onMessage, ports_.back().get());
  }
  // Test thread: republishes what was queued since the last call.
  void pump() {
    std::vector<Pending> batch;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      batch.swap(pending_);
    }
    for (const Pending& p : batch) {
      for (const auto& to : ports_) {
        if (to->robot_id == p.from) continue;
        if (std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < drop_share_) {
          ++dropped_;
          continue;
        }
        ++forwarded_;
        to->lcm->publish(p.channel, p.bytes.data(), static_cast<unsigned>(p.bytes.size()));
      }
    }
  }
  std::uint64_t forwarded() const { return forwarded_; }
  std::uint64_t dropped() const { return dropped_; }

 private:
  struct Pending {
    int from;
    std::string channel;
    std::vector<std::uint8_t> bytes;
  };
  static void onMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
    auto* port = static_cast<Port*>(user);
    core::AuctionMessage m;
    const auto* data = static_cast<const std::uint8_t*>(rbuf->data);
    const auto r = hal::decodeAuctionMessage(data, rbuf->data_size, -1, -1, &m);
    if (r != hal::AuctionDecodeResult::kOk || auctionSender(m) != port->robot_id) return;
    std::lock_guard<std::mutex> lock(port->bridge->mutex_);
    port->bridge->pending_.push_back(
        {port->robot_id, channel, std::vector<std::uint8_t>(data, data + rbuf->data_size)});
  }

  double drop_share_;
  std::mt19937 rng_;                           // test thread
  std::uint64_t forwarded_ = 0, dropped_ = 0;  // test thread
  std::vector<std::unique_ptr<Port>> ports_;   // fixed before the transports start
  std::mutex mutex_;
  std::vector<Pending> pending_;
};

// Three robots with motion.policy coverage in the hall, each loop with its own LCM (memq) and
// transport, joined on the auction channels: the auctioneer's role rotates, every robot wins
// goals and drives to them with the path follower, and no goal is held by two robots for long.
// With `drop_share` of the auction messages lost the same holds, only slower.
void runCoverageTeam(double drop_share, std::uint32_t seed) {
  const int ids[3] = {1, 2, 3};
  const core::Pose2 starts[3] = {{10.0, 10.0, 0.0}, {4.0, 8.0, 0.0}, {16.0, 8.0, M_PI}};
  AuctionBridge bridge(drop_share, seed);
  std::vector<std::unique_ptr<LoopRig>> rigs;
  for (int k = 0; k < 3; ++k) {
    FakeWorldOptions wo;
    wo.start = starts[k];
    wo.seed = seed + static_cast<std::uint32_t>(k);
    auto rig = std::make_unique<LoopRig>(wo);
    rig->options_.robot_id = ids[k];
    MotionConfig& m = rig->options_.motion;
    m.policy = MotionPolicy::kCoverage;
    m.coverage_start_s = 2.0;
    m.coverage.auction.team_ids = {1, 2, 3};
    // The loops run in lockstep on this thread while the LCM threads deliver: windows of a few
    // cycles of robot time so delivery in real time never decides the outcome.
    m.coverage.auction.bid_timeout_ms = 500;
    m.coverage.auction.ack_timeout_ms = 400;
    m.coverage.goals.min_goal_separation_m = 4.0;
    rig->lcm_ = std::make_unique<::lcm::LCM>("memq://");
    bridge.add(ids[k], rig->lcm_.get());
    rigs.push_back(std::move(rig));
  }
  for (int k = 0; k < 3; ++k) {  // every instance joined: the LCM threads may start
    LoopRig* rig = rigs[static_cast<std::size_t>(k)].get();
    const std::vector<std::string> channels = auctionChannels(rig->options_.motion, ids[k]);
    ASSERT_EQ(channels.size(), 6u);  // four auction channels, the two teammates' goals
    auto transport = LcmTransport::create(rig->lcm_.get(), channels);
    ASSERT_TRUE(transport.isOk()) << transport.status().toString();
    rig->transport_ = std::move(*transport);
    rig->build();
    ASSERT_NE(rig->loop_, nullptr);
    ASSERT_NE(rig->loop_->coverage(), nullptr);
  }
  // 120 s of robot time. Per cycle: who holds which goal ((owner, id) and place).
  const int cycles = 1200;
  int all_three_distinct = 0;  // cycles in which all three held goals, pairwise distinct
  int duplicate_streak = 0, longest_duplicate = 0;
  for (int c = 0; c < cycles; ++c) {
    for (auto& r : rigs) r->cycles(1);
    usleep(300);  // let the LCM threads copy what the loops published
    bridge.pump();
    usleep(300);  // ... and deliver the copies
    const core::HeldGoal* held[3];
    int holding = 0;
    for (int k = 0; k < 3; ++k) {
      held[k] = rigs[k]->loop_->coverage()->auction().activeGoal();
      if (held[k] != nullptr) ++holding;
    }
    bool duplicate = false;
    for (int a = 0; a < 3; ++a) {
      for (int b = a + 1; b < 3; ++b) {
        if (held[a] == nullptr || held[b] == nullptr) continue;
        const bool same =
            (held[a]->owner_id == held[b]->owner_id && held[a]->goal_id == held[b]->goal_id) ||
            std::hypot(held[a]->x_m - held[b]->x_m, held[a]->y_m - held[b]->y_m) < 0.5;
        duplicate = duplicate || same;
      }
    }
    if (holding == 3 && !duplicate) ++all_three_distinct;
    duplicate_streak = duplicate ? duplicate_streak + 1 : 0;
    longest_duplicate = std::max(longest_duplicate, duplicate_streak);
  }
  for (auto& r : rigs) r->transport_->stop();
  std::uint64_t epochs = 0;
  for (int k = 0; k < 3; ++k) {
    const RtLoop& loop = *rigs[k]->loop_;
    const core::AuctionCounters& ac = loop.coverage()->auction().counters();
    const core::CoverageMotionStats& cs = loop.coverage()->stats();
    SCOPED_TRACE("robot " + std::to_string(ids[k]));
    EXPECT_GT(loop.counters().auction_in, 0u);
    EXPECT_GT(loop.counters().auction_out, 0u);
    EXPECT_EQ(loop.counters().auction_malformed, 0u);
    EXPECT_GE(ac.goals_won, 1u);
    EXPECT_GE(cs.goals_started, 1u);
    EXPECT_GT(loop.counters().coverage_scans, 0u);  // the path follower drove
    EXPECT_GT(loop.counters().commands, 600u);      // half the run at least (tracking may drop)
    // The status message carries the coverage and auction counters (as of its last second).
    const StatusReporter& st = loop.status();
    std::int64_t status_in = -1, status_won = -1;
    for (int i = 0; i < st.count(); ++i) {
      if (st.name(i) == "auction.messages_in") status_in = st.value(i);
      if (st.name(i) == "auction.goals_won") status_won = st.value(i);
    }
    EXPECT_GT(status_in, 0);
    EXPECT_GE(status_won, 1);
    epochs += ac.epochs_run;
    std::printf(
        "loss %.0f %%: robot %d: %llu auction messages in, %llu out, %llu epochs run, %llu goals "
        "won, %llu started, %llu reached, %llu covered on approach, %llu abandoned, %llu scans "
        "driven by the follower; "
        "stalls %llu, stale %llu, lost stops %llu, refused %llu, faults %llu/%llu, mode %d\n",
        100.0 * drop_share, ids[k], static_cast<unsigned long long>(loop.counters().auction_in),
        static_cast<unsigned long long>(loop.counters().auction_out),
        static_cast<unsigned long long>(ac.epochs_run),
        static_cast<unsigned long long>(ac.goals_won),
        static_cast<unsigned long long>(cs.goals_started),
        static_cast<unsigned long long>(cs.goals_reached),
        static_cast<unsigned long long>(cs.goals_covered),
        static_cast<unsigned long long>(cs.goals_abandoned),
        static_cast<unsigned long long>(loop.counters().coverage_scans),
        static_cast<unsigned long long>(loop.counters().stalls),
        static_cast<unsigned long long>(loop.counters().stale_scans),
        static_cast<unsigned long long>(loop.counters().stops_lost),
        static_cast<unsigned long long>(loop.counters().publish_refused),
        static_cast<unsigned long long>(loop.counters().laser_faults),
        static_cast<unsigned long long>(loop.counters().base_faults), loop.mode());
  }
  // The rotation: more than one robot ran an epoch in 120 s (interval 10 s).
  int auctioneers = 0;
  for (auto& r : rigs) auctioneers += r->loop_->coverage()->auction().counters().epochs_run > 0;
  EXPECT_GE(auctioneers, 2);
  EXPECT_GE(epochs, 3u);
  EXPECT_GT(all_three_distinct, 0);
  // Never the same goal at two robots for longer than a lease (7 s = 70 cycles).
  EXPECT_LE(longest_duplicate, 70);
  std::printf(
      "loss %.0f %%: %d of %d cycles with all three robots holding distinct goals; longest "
      "duplicate holding %d cycles; bridge forwarded %llu, dropped %llu\n",
      100.0 * drop_share, all_three_distinct, cycles, longest_duplicate,
      static_cast<unsigned long long>(bridge.forwarded()),
      static_cast<unsigned long long>(bridge.dropped()));
}

TEST(RtLoopTest, ThreeCoverageRobotsShareGoalsByAuctionOverLcm) { runCoverageTeam(0.0, 11); }

TEST(RtLoopTest, ThreeCoverageRobotsShareGoalsWith30PercentOfAuctionMessagesLost) {
  runCoverageTeam(0.3, 12);
}

TEST(SupervisorTest, StopsTheBaseWhenALoopCycleMissesItsDeadline) {
  FakeHall hall;
  FakeWorld world(&hall, FakeWorldOptions{});
  LoopHeartbeat heartbeat;
  LogRing log;
  SupervisorOptions o;
  o.deadline_us = 500000;
  o.systemd_notify = false;
  Supervisor supervisor(o, &world, world.base(), &heartbeat, &log);
  world.base()->command(0.5, 0.1);
  heartbeat.busy_since_us.store(world.now());
  world.sleepUntil(world.now() + 400000);
  supervisor.checkOnce();
  EXPECT_EQ(supervisor.watchdogStops(), 0u);
  world.sleepUntil(world.now() + 200000);  // busy 600 ms
  supervisor.checkOnce();
  EXPECT_EQ(supervisor.watchdogStops(), 1u);
  double v = 1, w = 1;
  world.lastCommand(&v, &w);
  EXPECT_EQ(v, 0.0);
  supervisor.checkOnce();  // the same stuck cycle is acted on once
  EXPECT_EQ(supervisor.watchdogStops(), 1u);
  heartbeat.busy_since_us.store(-1);  // waiting for a scan is not a missed deadline
  world.sleepUntil(world.now() + 5000000);
  supervisor.checkOnce();
  EXPECT_EQ(supervisor.watchdogStops(), 1u);
  // The watchdog is petted only while cycles complete.
  const std::uint64_t pets = supervisor.watchdogPets();
  supervisor.checkOnce();
  EXPECT_EQ(supervisor.watchdogPets(), pets);
  heartbeat.cycles.fetch_add(1);
  supervisor.checkOnce();
  EXPECT_EQ(supervisor.watchdogPets(), pets + 1);
}

TEST(StatusReporterTest, RefusesBadNamesAndTooManyCounters) {
  StatusReporter r(1);
  EXPECT_TRUE(r.add("scans").isOk());
  EXPECT_FALSE(r.add("scans").isOk());
  EXPECT_FALSE(r.add("Bad-Name").isOk());
  EXPECT_FALSE(r.add(std::string(49, 'a')).isOk());
  for (int i = 1; i < deltamap::robot_status_t::MAX_COUNTERS; ++i) {
    ASSERT_TRUE(r.add("c" + std::to_string(i)).isOk());
  }
  EXPECT_EQ(r.add("one_too_many").status().code(), core::StatusCode::kOutOfRange);
  std::vector<std::uint8_t> buffer(kMaxOutboundBytes);
  const int size = r.encode(kModeMonitoring, 0.5f, 3, 10, 20, buffer.data(), buffer.size());
  ASSERT_GT(size, 0);
  deltamap::robot_status_t m;
  EXPECT_TRUE(hal::checkedDecode(buffer.data(), static_cast<std::size_t>(size), &m).isOk());
}

}  // namespace
}  // namespace deltamap::daemon
