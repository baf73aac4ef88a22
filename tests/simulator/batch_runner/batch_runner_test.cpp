#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <stdlib.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "hal/files/ros_map.h"
#include "simulator/batch_runner/batch_runner.h"
#include "simulator/batch_runner/delta_mapper_brain.h"
#include "simulator/batch_runner/robot_brain.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/batch_runner/wander_brain.h"

namespace deltamap::sim {
namespace {

const std::string kConfig = std::string(DELTAMAP_SOURCE_DIR) + "/config";

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A folder of this test's own (CTest runs tests in parallel: no fixed names).
std::string outDir(const std::string& name) {
  std::string pattern = ::testing::TempDir() + "/sim_test_" + name + "_XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) ADD_FAILURE() << "mkdtemp " << pattern;
  return pattern;
}

// A short three-robot scenario with frequent forklift changes.
Scenario shortScenario() {
  auto s = loadScenarioFile(kConfig + "/demo.yaml");
  EXPECT_TRUE(s.isOk()) << s.status().toString();
  Scenario sc = *s;
  sc.duration_s = 20.0;
  sc.forklift.start_s = 2.0;
  sc.forklift.period_s = 3.0;
  sc.acceptance_period_s = 5.0;
  return sc;
}

TEST(ScenarioTest, ShippedScenariosParse) {
  for (const char* name : {"demo.yaml", "test1.yaml", "test2.yaml", "test3.yaml"}) {
    auto s = loadScenarioFile(kConfig + "/" + name);
    ASSERT_TRUE(s.isOk()) << name << ": " << s.status().toString();
    EXPECT_EQ(s->robots.size(), 3u) << name;
    EXPECT_EQ(s->layout.blocks.size(), 4u) << name;
  }
  auto t1 = loadScenarioFile(kConfig + "/test1.yaml");
  EXPECT_DOUBLE_EQ(t1->forklift.period_s, 60.0);
  EXPECT_EQ(t1->runs, 10);
  auto t2 = loadScenarioFile(kConfig + "/test2.yaml");
  EXPECT_DOUBLE_EQ(t2->forklift.period_s, 120.0);
  EXPECT_GT(t2->duration_s, 9.0 * 3600.0);
  auto t3 = loadScenarioFile(kConfig + "/test3.yaml");
  const auto& r = t3->robots;
  EXPECT_TRUE(r[0].role.delta_mapping && r[0].role.send_maps);
  EXPECT_TRUE(!r[1].role.delta_mapping && !r[1].role.send_maps && r[1].role.receive_maps);
  EXPECT_TRUE(!r[2].role.delta_mapping && !r[2].role.send_maps && !r[2].role.receive_maps);
  auto demo = loadScenarioFile(kConfig + "/demo.yaml");
  EXPECT_DOUBLE_EQ(demo->duration_s, 600.0);
}

TEST(ScenarioTest, BadScenariosGiveClearErrors) {
  struct Case {
    const char* yaml;
    const char* expect;
    bool add_robots;
  };
  const std::string robots = "robots: [{start: [2.5, 2.5, 0]}]\n";
  const Case cases[] = {
      {"duration_s: 10\n", "robots", false},
      {"speed: 3\n", "unknown key 'speed'", true},
      {"duration_s: -1\n", "duration_s", true},
      {"physics_dt_s: 0.01\nodometry_period_s: 0.015\n", "odometry_period_s", true},
      {"laser: {beam_count: 1000}\n", "beam_count", true},
      {"laser: {colour: red}\n", "unknown key 'colour'", true},
      {"forklift: {period_s: 0}\n", "period_s", true},
      {"network: {loss_probability: 2}\n", "loss_probability", true},
      {"layout: /nonexistent/layout.yaml\n", "layout", true},
      {"encoders: {left_radius_error: 0.9}\n", "radius_error", true},
  };
  for (const Case& c : cases) {
    const std::string text = std::string(c.yaml) + (c.add_robots ? robots : "");
    auto s = parseScenario(YAML::Load(text), "");
    ASSERT_FALSE(s.isOk()) << c.yaml;
    EXPECT_NE(s.status().message().find(c.expect), std::string::npos)
        << c.yaml << " -> " << s.status().message();
  }
  auto dup = parseScenario(
      YAML::Load("robots: [{name: a, start: [2, 2, 0]}, {name: a, start: [3, 3, 0]}]"), "");
  ASSERT_FALSE(dup.isOk());
  EXPECT_NE(dup.status().message().find("duplicate"), std::string::npos);
  auto start = parseScenario(YAML::Load("robots: [{start: [2, 2]}]"), "");
  ASSERT_FALSE(start.isOk());
  EXPECT_NE(start.status().message().find("start"), std::string::npos);
}

TEST(ScenarioTest, ProfilesSetTheNoiseAndKeysOverrideSingleFields) {
  const std::string robots = "robots: [{start: [2.5, 2.5, 0]}]\n";
  auto s = parseScenario(YAML::Load("encoders: {profile: p3dx, random_sigma_per_sqrt_m: 0.004}\n"
                                    "laser: {profile: lms200, beam_count: 361}\n" +
                                    robots),
                         "");
  ASSERT_TRUE(s.isOk()) << s.status().toString();
  EXPECT_EQ(s->encoders.slip_model, SlipModel::kTraction);
  EXPECT_DOUBLE_EQ(s->encoders.left_radius_error, 0.004);
  EXPECT_DOUBLE_EQ(s->encoders.random_sigma_per_sqrt_m, 0.004);  // overridden
  // The firmware's wheel base carries the profile's 1 % type B error.
  EXPECT_DOUBLE_EQ(s->odometry.wheel_base_m, s->dynamics.wheel_base_m * 1.01);
  EXPECT_EQ(s->laser.beam_count, 361);
  EXPECT_DOUBLE_EQ(s->laser.noise_sigma_m, 0.005);
  EXPECT_GT(s->laser.beam_divergence_rad, 0.0);
  // The paper profile is the paper files' noise, wheel base included, bit for bit.
  auto file = loadScenarioFile(kConfig + "/single-robot.yaml");
  auto paper = parseScenario(YAML::Load("encoders: {profile: paper}\n" + robots), "");
  ASSERT_TRUE(file.isOk() && paper.isOk());
  EXPECT_EQ(paper->encoders.left_radius_error, file->encoders.left_radius_error);
  EXPECT_EQ(paper->encoders.random_sigma_per_sqrt_m, file->encoders.random_sigma_per_sqrt_m);
  EXPECT_EQ(paper->encoders.slip_events_per_m, file->encoders.slip_events_per_m);
  EXPECT_EQ(paper->encoders.slip_model, SlipModel::kStep);
  EXPECT_EQ(paper->odometry.wheel_base_m, file->odometry.wheel_base_m);
  for (const char* bad :
       {"encoders: {profile: pioneer}\n", "encoders: {slip_model: skid}\n",
        "laser: {profile: lms291}\n", "encoders: {profile: p3dx, slip_duration_min_s: 2}\n",
        "laser: {dropout_probability: 1.5}\n"}) {
    auto r = parseScenario(YAML::Load(std::string(bad) + robots), "");
    EXPECT_FALSE(r.isOk()) << bad;
  }
}

TEST(ScenarioTest, GeneratedLayoutsAndAutoStarts) {
  auto s = parseScenario(YAML::Load("layout: {generate: {seed: 7}}\n"
                                    "robots: [{start: auto}, {start: auto}]\n"),
                         "");
  ASSERT_TRUE(s.isOk()) << s.status().toString();
  ASSERT_TRUE(s->layout.generated);
  ASSERT_GE(s->layout.start_poses.size(), 2u);
  EXPECT_EQ(s->robots[1].start.x_m, s->layout.start_poses[1].x_m);
  EXPECT_EQ(s->robots[1].start.theta_rad, s->layout.start_poses[1].theta_rad);
  auto too_many = parseScenario(YAML::Load("robots: [{start: auto}]\n"), "");  // Fig. 4 built in
  ASSERT_FALSE(too_many.isOk());
  EXPECT_NE(too_many.status().message().find("auto"), std::string::npos);
  // deltamap-sim --layout: the shipped layouts all load, the robots take their start poses.
  for (const char* name :
       {"fig4", "gen-t1", "gen-t2", "gen-t3", "gen-e1", "gen-e2", "gen-e3", "gen-e4"}) {
    Scenario sc = *s;
    ASSERT_TRUE(replaceLayout(kConfig + "/layouts/" + name + ".yaml", &sc).isOk()) << name;
    EXPECT_EQ(sc.layout.name, name == std::string("fig4") ? "paper-fig4" : name);
    EXPECT_EQ(sc.robots[0].start.x_m, sc.layout.start_poses[0].x_m) << name;
  }
  for (const char* name : {"single-robot-p3dx.yaml", "single-robot-harsh.yaml"}) {
    auto t = loadScenarioFile(kConfig + "/" + name);
    ASSERT_TRUE(t.isOk()) << name << ": " << t.status().toString();
    EXPECT_EQ(t->encoders.slip_model, SlipModel::kTraction) << name;
    EXPECT_GT(t->laser.dropout_probability, 0.0) << name;
    EXPECT_DOUBLE_EQ(t->duration_s, 7200.0);
  }
}

TEST(BatchRunnerTest, GeneratedLayoutRunsWithTheForkliftBody) {
  auto s = loadScenarioFile(kConfig + "/single-robot-p3dx.yaml");
  ASSERT_TRUE(s.isOk()) << s.status().toString();
  Scenario sc = *s;
  sc.duration_s = 150.0;
  sc.forklift.start_s = 5.0;
  sc.forklift.period_s = 30.0;
  sc.snapshot_period_s = 0.0;
  RunnerOptions opt;
  opt.progress = false;
  const std::string dir = outDir("gen_body");
  RunResult r;
  ASSERT_TRUE(runOnce(sc, 100, dir, opt, &r, nullptr).isOk());
  EXPECT_TRUE(r.forklift_body);
  EXPECT_GE(r.changes, 2);
  EXPECT_GT(r.forklift.distance_m, 20.0);
  const std::string csv = readAll(dir + "/forklift.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 151);  // header + one row per second
  auto summary = YAML::LoadFile(dir + "/summary.yaml");
  EXPECT_EQ(summary["result"]["forklift"]["jobs"].as<int>(), static_cast<int>(r.forklift.jobs));
  EXPECT_EQ(summary["layout"].as<std::string>(), "gen-t1");
  // The layout picture of deltamap-sim --layout-png.
  ASSERT_TRUE(saveLayoutPng(sc, 100, dir + "/layout.png").isOk());
  EXPECT_GT(readAll(dir + "/layout.png").size(), 1000u);
}

TEST(BatchRunnerTest, PaperProfilesGiveByteIdenticalOutputs) {
  // config/single-robot.yaml as shipped against the same file with its noise given by the
  // paper profiles: every output byte the same.
  YAML::Node root = YAML::LoadFile(kConfig + "/single-robot.yaml");
  auto explicit_values = parseScenario(root, kConfig);
  YAML::Node n = root["scenario"];
  n["encoders"] = YAML::Load("{profile: paper}");
  n.remove("odometry");
  n["laser"] = YAML::Load("{profile: paper, beam_count: 181, range_max_m: 8.183, rate_hz: 10}");
  auto profiles = parseScenario(root, kConfig);
  ASSERT_TRUE(explicit_values.isOk() && profiles.isOk()) << profiles.status().toString();
  Scenario a = *explicit_values, b = *profiles;
  a.duration_s = b.duration_s = 90.0;
  a.forklift.start_s = b.forklift.start_s = 5.0;
  a.forklift.period_s = b.forklift.period_s = 10.0;
  RunnerOptions opt;
  opt.progress = false;
  const std::string da = outDir("paper_a"), db = outDir("paper_b");
  RunResult ra, rb;
  ASSERT_TRUE(runOnce(a, 100, da, opt, &ra, nullptr).isOk());
  ASSERT_TRUE(runOnce(b, 100, db, opt, &rb, nullptr).isOk());
  EXPECT_GT(ra.changes, 5);
  for (const char* f : {"robot_r1.csv", "changes.csv", "changes_seen.csv", "acceptance.csv",
                        "robot_r1_map.pgm", "audit_r1.csv"}) {
    const std::string x = readAll(da + "/" + f);
    ASSERT_FALSE(x.empty()) << f;
    EXPECT_EQ(x, readAll(db + "/" + f)) << f;
  }
}

TEST(BatchRunnerTest, SameSeedGivesIdenticalOutputsDifferentSeedDoesNot) {
  const Scenario sc = shortScenario();
  RunnerOptions opt;
  opt.progress = false;
  const std::string a = outDir("det_a"), b = outDir("det_b"), c = outDir("det_c");
  RunResult ra, rb, rc;
  ASSERT_TRUE(runOnce(sc, 7, a, opt, &ra, nullptr).isOk());
  ASSERT_TRUE(runOnce(sc, 7, b, opt, &rb, nullptr).isOk());
  ASSERT_TRUE(runOnce(sc, 8, c, opt, &rc, nullptr).isOk());
  EXPECT_GT(ra.changes, 3);
  for (const char* f :
       {"robot_r1.csv", "robot_r2.csv", "robot_r3.csv", "changes.csv", "changes_seen.csv",
        "acceptance.csv", "world_truth.pgm", "robot_r1_timemap.pgm", "traces.png"}) {
    const std::string x = readAll(a + "/" + f);
    ASSERT_FALSE(x.empty()) << f;
    EXPECT_EQ(x, readAll(b + "/" + f)) << f;
  }
  EXPECT_NE(readAll(a + "/robot_r1.csv"), readAll(c + "/robot_r1.csv"));
  EXPECT_NE(readAll(a + "/changes.csv"), readAll(c + "/changes.csv"));
  // 20 s at 1 Hz: header + 21 rows.
  const std::string csv = readAll(a + "/robot_r2.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 22);
  EXPECT_TRUE(std::filesystem::exists(a + "/robot_r1_map.yaml"));
  EXPECT_TRUE(std::filesystem::exists(a + "/summary.yaml"));
  auto summary = YAML::LoadFile(a + "/summary.yaml");
  EXPECT_EQ(summary["result"]["changes"].as<int>(), ra.changes);
  EXPECT_EQ(summary["result"]["robots"].size(), 3u);
  for (const RobotRunResult& r : ra.robots) {
    EXPECT_GT(r.distance_m, 3.0) << r.name;
    EXPECT_EQ(r.brain, "delta_mapper");
    EXPECT_LT(r.mean_error_m, 0.3) << r.name;  // the pipeline tracks against its map
    EXPECT_GT(r.final_acceptance, 0.9) << r.name;
  }
}

TEST(BatchRunnerTest, RunScenarioWritesEq5AcrossRuns) {
  Scenario sc = shortScenario();
  sc.duration_s = 6.0;
  sc.runs = 2;
  sc.seed = 40;
  const std::string out = outDir("multi");
  std::vector<RunResult> results;
  ASSERT_TRUE(runScenario(sc, out, false, &results).isOk());
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[1].seed, 41u);
  EXPECT_TRUE(std::filesystem::exists(out + "/run-40/robot_r1.csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/run-41/robot_r1.csv"));
  const std::string eq5 = readAll(out + "/localization_error_eq5.csv");
  EXPECT_EQ(eq5.rfind("t_s,mean_error_m,contributors\n0.000,0.000000,6\n", 0), 0u) << eq5;
  auto summary = YAML::LoadFile(out + "/summary.yaml");
  EXPECT_EQ(summary["runs"].as<int>(), 2);
  EXPECT_EQ(summary["per_run"].size(), 2u);
}

TEST(BatchRunnerTest, RosMapAsStaticPartWithSlots) {
  // A 12 × 8 m room saved as a ROS map, with two container slots given as rectangles.
  const std::string dir = outDir("rosmap");
  std::filesystem::create_directories(dir);
  core::ProbabilityGrid room;
  room.geometry = *core::GridGeometry::create({-1.0, -2.0, 0.0}, 0.05, 240, 160);
  room.cells.assign(240 * 160, 0);
  for (int y = 0; y < 160; ++y) {
    for (int x = 0; x < 240; ++x) {
      if (x < 4 || y < 4 || x >= 236 || y >= 156) room.cells[y * 240 + x] = 100;
    }
  }
  ASSERT_TRUE(hal::saveRosMap(dir + "/room.yaml", room).isOk());
  std::ofstream(dir + "/layout.yaml")
      << "layout:\n  name: room\n  static_map: room.yaml\n"
      << "  initial_fill: 1.0\n"
      << "  slots:\n    - [6, 2, 1.2, 1.2]\n    - [8, 2, 1.2, 1.2]\n";
  std::ofstream(dir + "/scenario.yaml")
      << "scenario:\n  duration_s: 4\n  layout: layout.yaml\n"
      << "  forklift: {period_s: 1, start_s: 1, clearance_m: 0.5}\n"
      << "  robots:\n    - {name: solo, start: [1.0, 0.0, 0]}\n";
  auto sc = loadScenarioFile(dir + "/scenario.yaml");
  ASSERT_TRUE(sc.isOk()) << sc.status().toString();
  RunnerOptions opt;
  opt.progress = false;
  RunResult rr;
  ASSERT_TRUE(runOnce(*sc, 5, dir + "/out", opt, &rr, nullptr).isOk());
  auto initial = hal::loadRosMap(dir + "/out/world_initial.yaml");
  ASSERT_TRUE(initial.isOk()) << initial.status().toString();
  EXPECT_TRUE(initial->geometry.sameAs(room.geometry));
  const core::CellIndex slot = initial->geometry.worldToCell(6.6, 2.6);
  const core::CellIndex free_cell = initial->geometry.worldToCell(4.0, 0.0);
  const core::CellIndex wall = initial->geometry.worldToCell(-0.95, 0.0);
  EXPECT_EQ(initial->cells[initial->geometry.linear(slot)], 100);
  EXPECT_EQ(initial->cells[initial->geometry.linear(free_cell)], 0);
  EXPECT_EQ(initial->cells[initial->geometry.linear(wall)], 100);
  EXPECT_GE(rr.changes, 2);  // both slots emptied (then maybe refilled) by the forklift
}

core::Scan uniformScan(double range_m) {
  core::Scan s;
  s.beam_count = 181;
  s.angle_min_rad = -1.5707963267948966;
  s.angle_increment_rad = 3.141592653589793 / 180.0;
  s.range_max_m = 8.0;
  for (int i = 0; i < s.beam_count; ++i) s.ranges_m[i] = static_cast<float>(range_m);
  return s;
}

TEST(WanderPolicyTest, AvoidsObstaclesAndEscapesStallsTheRightWay) {
  WanderPolicy p(WanderOptions{}, 1);
  double v = 0, w = 0;
  p.onScan(uniformScan(6.0));
  p.command(&v, &w);
  EXPECT_DOUBLE_EQ(v, WanderOptions{}.cruise_v_mps);
  p.onScan(uniformScan(0.9));  // something ahead: slow down and turn
  p.command(&v, &w);
  EXPECT_GT(v, 0.0);
  EXPECT_LT(v, WanderOptions{}.cruise_v_mps);
  EXPECT_NE(w, 0.0);
  p.onScan(uniformScan(0.3));  // very close: turn in place
  p.command(&v, &w);
  EXPECT_EQ(v, 0.0);
  EXPECT_NE(w, 0.0);
  // Stalled with the way ahead clear (blocked from behind): move forward, never back.
  p.onStall();
  p.onScan(uniformScan(6.0));
  p.command(&v, &w);
  EXPECT_GT(v, 0.0);
  // Stalled with the way ahead blocked: back off.
  p.onStall();
  p.onScan(uniformScan(0.3));
  p.command(&v, &w);
  EXPECT_LT(v, 0.0);
}

// Δ-mapping robots run the daemon's map exchange (daemon::MapExchange) over the simulated
// network: the same LCM messages on their channels, counted in the run's summary.
TEST(BatchRunnerTest, DeltaMapperTeamRunsTheMapExchangeOverTheSimulatedNetwork) {
  Scenario sc = shortScenario();
  sc.duration_s = 60.0;
  sc.forklift.start_s = 1.0;
  sc.forklift.period_s = 1.0;
  sc.robots.resize(2);
  for (auto& r : sc.robots) r.brain = "delta_mapper";
  sc.network.default_link.loss_probability = 0.3;
  RunnerOptions opt;
  opt.progress = false;
  opt.write_maps = false;
  const std::string out = outDir("exchange");
  RunResult rr;
  ASSERT_TRUE(runOnce(sc, 12, out, opt, &rr, nullptr).isOk());
  ASSERT_EQ(rr.robots.size(), 2u);
  std::uint64_t dispatches = 0, received = 0;
  for (const RobotRunResult& r : rr.robots) {
    ASSERT_TRUE(r.has_exchange) << r.name;
    const daemon::ExchangeCounters& c = r.exchange;
    // Digests go out from the start (the robots track), so each robot hears the other.
    EXPECT_GT(c.digests_sent, 0u) << r.name;
    EXPECT_GT(c.digests_accepted, 0u) << r.name;
    EXPECT_GT(c.channel[static_cast<std::size_t>(daemon::ExchangeChannel::kDigest)].bytes_sent, 0u);
    // Nothing the team sent was refused (the simulated network does not loop messages back).
    for (std::uint64_t n : c.refused) EXPECT_EQ(n, 0u) << r.name;
    EXPECT_GT(r.whole_map_wire_bytes, 0);
    EXPECT_GT(r.whole_map_raw_bytes, r.whole_map_wire_bytes);
    dispatches += c.dispatches;
    received += c.tiles_received;
  }
  std::printf("exchange run: %llu dispatches, %llu tiles received\n",
              static_cast<unsigned long long>(dispatches),
              static_cast<unsigned long long>(received));
  if (dispatches > 0) {
    EXPECT_GT(received, 0u);
  }
  const std::string summary = readAll(out + "/summary.yaml");
  EXPECT_NE(summary.find("mean_dispatch_vs_whole_map_wire"), std::string::npos);
  EXPECT_NE(summary.find("tx_tiles"), std::string::npos);
}

// A test brain: drives straight, counts what it gets and talks to its team mates.
struct ProbeCounts {
  int scans = 0;
  int odometry = 0;
  int messages = 0;
  bool roles_ok = true;
};
ProbeCounts g_probe;

class ProbeBrain final : public RobotBrain {
 public:
  explicit ProbeBrain(const BrainContext& c) : c_(c) {}
  void onScan(const core::Scan& scan, const core::Odometry& odometry) override {
    ++g_probe.scans;
    last_ = odometry;
    const std::uint8_t msg[2] = {static_cast<std::uint8_t>(c_.robot_index),
                                 static_cast<std::uint8_t>(scan.beam_count & 0xff)};
    if (c_.role.send_maps) c_.peers->broadcast(msg, sizeof(msg));
  }
  void onOdometry(const core::Odometry&) override { ++g_probe.odometry; }
  void onPeerMessage(int from, const std::uint8_t* data, std::size_t size) override {
    ++g_probe.messages;
    g_probe.roles_ok = g_probe.roles_ok && size == 2 && data[0] == from && from != c_.robot_index;
  }
  core::Pose2 estimatedPose() const override { return c_.T_world_odom.compose(last_.pose); }
  void velocityCommand(double* v, double* w) override {
    *v = 0.3;
    *w = 0.0;
  }

 private:
  BrainContext c_;
  core::Odometry last_;
};

TEST(BrainFactoryTest, RunnerHostsARegisteredBrain) {
  BrainFactory::instance().add("probe", [](const BrainContext& c) {
    return core::Result<std::unique_ptr<RobotBrain>>(std::make_unique<ProbeBrain>(c));
  });
  Scenario sc = shortScenario();
  sc.duration_s = 2.0;
  for (auto& r : sc.robots) r.brain = "probe";
  sc.robots[2].role.send_maps = false;
  g_probe = {};
  RunnerOptions opt;
  opt.progress = false;
  opt.write_maps = false;
  RunResult rr;
  ASSERT_TRUE(runOnce(sc, 3, outDir("probe"), opt, &rr, nullptr).isOk());
  EXPECT_EQ(g_probe.scans, 3 * 20);         // 10 Hz for 2 s (phases staggered, all in range)
  EXPECT_EQ(g_probe.odometry, 3 * 20);      // one sample per 0.1 s SIP cycle
  EXPECT_GT(g_probe.messages, 2 * 2 * 15);  // two senders, two receivers, small latency
  EXPECT_TRUE(g_probe.roles_ok);
  for (const RobotRunResult& r : rr.robots) {
    EXPECT_EQ(r.final_acceptance, -1.0);  // no map
    EXPECT_NEAR(r.distance_m, 0.3 * 2.0, 0.15);
  }
}

// The Δ-mapping brain behind a forwarding shell that reports, when the runner destroys it,
// how many local Δ-mapping jobs it ran and the audit it kept (the runner owns its brains).
struct AuditProbe {
  int brains = 0;
  std::uint64_t jobs_run = 0;
  std::string audit;
};
AuditProbe g_audit;

class AuditedDeltaMapperBrain final : public RobotBrain {
 public:
  explicit AuditedDeltaMapperBrain(std::unique_ptr<RobotBrain> inner)
      : inner_(std::move(inner)), brain_(static_cast<DeltaMapperBrain*>(inner_.get())) {
    ++g_audit.brains;
  }
  ~AuditedDeltaMapperBrain() override {
    g_audit.jobs_run = brain_->stats().jobs_run;
    g_audit.audit = brain_->auditCsv();
  }
  void onScan(const core::Scan& scan, const core::Odometry& odometry) override {
    inner_->onScan(scan, odometry);
  }
  void onOdometry(const core::Odometry& odometry) override { inner_->onOdometry(odometry); }
  void onTeamMessage(int from, const char* channel, const std::uint8_t* data,
                     std::size_t size) override {
    inner_->onTeamMessage(from, channel, data, size);
  }
  core::Pose2 estimatedPose() const override { return inner_->estimatedPose(); }
  void velocityCommand(double* v, double* w) override { inner_->velocityCommand(v, w); }
  const core::OccupancyGrid* map() const override { return inner_->map(); }
  const core::TimeMap* timeMap() const override { return inner_->timeMap(); }
  void onStall() override { inner_->onStall(); }
  std::string auditCsv() const override { return inner_->auditCsv(); }

 private:
  std::unique_ptr<RobotBrain> inner_;
  DeltaMapperBrain* brain_;
};

TEST(BatchRunnerTest, DeltaMapperRobotWritesOneAuditRowPerJob) {
  BrainFactory::instance().add("audited_delta_mapper", [](const BrainContext& c) {
    auto inner = DeltaMapperBrain::create(c);
    if (!inner.isOk()) return inner;
    return core::Result<std::unique_ptr<RobotBrain>>(
        std::make_unique<AuditedDeltaMapperBrain>(std::move(*inner)));
  });
  Scenario sc = shortScenario();
  sc.duration_s = 120.0;  // a few simulated seconds per wall-clock tenth
  sc.forklift.start_s = 1.0;
  sc.forklift.period_s = 1.0;
  sc.robots.resize(2);
  sc.robots[0].brain = "audited_delta_mapper";
  sc.robots[1].brain = "wander";
  g_audit = {};
  RunnerOptions opt;
  opt.progress = false;
  opt.write_maps = false;
  const std::string out = outDir("audit");
  RunResult rr;
  ASSERT_TRUE(runOnce(sc, 11, out, opt, &rr, nullptr).isOk());
  ASSERT_EQ(g_audit.brains, 1);
  std::printf("audit run: %d changes, %llu local Δ-mapping jobs\n", rr.changes,
              static_cast<unsigned long long>(g_audit.jobs_run));
  ASSERT_GE(g_audit.jobs_run, 1u);  // the scenario is short, yet some job must have run
  const std::string name0 = sc.robots[0].name, name1 = sc.robots[1].name;
  const std::string path = out + "/audit_" + name0 + ".csv";
  ASSERT_TRUE(std::filesystem::exists(path));
  const std::string csv = readAll(path);
  EXPECT_EQ(csv, g_audit.audit);
  const std::string header =
      "t_s,scans,accepted,dx_m,dy_m,dtheta_rad,acceptance,unsupported,suppressed,flipped,"
      "now_right,now_wrong,occ_to_free_wrong,free_to_occ_wrong,tracked_err_max_m,"
      "aligned_err_max_m,tracked_err_max_rad,aligned_err_max_rad,wrong_x0_m,wrong_y0_m,"
      "wrong_x1_m,wrong_y1_m,changed_structure_fraction,reason\n";
  ASSERT_EQ(csv.substr(0, header.size()), header);
  const long columns = std::count(header.begin(), header.end(), ',') + 1;
  std::istringstream lines(csv.substr(header.size()));
  std::string line;
  std::uint64_t rows = 0;
  int merged_rows = 0;
  while (std::getline(lines, line)) {
    ++rows;
    ASSERT_EQ(std::count(line.begin(), line.end(), ',') + 1, columns) << line;
    std::vector<std::string> f;
    std::istringstream fields(line);
    for (std::string v; std::getline(fields, v, ',');) f.push_back(v);
    ASSERT_EQ(static_cast<long>(f.size()), columns) << line;  // the reason is never empty
    EXPECT_GT(std::stod(f[0]), 0.0) << line;
    EXPECT_LE(std::stod(f[0]), sc.duration_s + 1.0) << line;
    EXPECT_GE(std::stoi(f[1]), 1) << line;  // scans of the episode
    ASSERT_TRUE(f[2] == "0" || f[2] == "1") << line;
    const long long flipped = std::stoll(f[9]), right = std::stoll(f[10]),
                    wrong = std::stoll(f[11]), eroded = std::stoll(f[12]),
                    phantom = std::stoll(f[13]);
    EXPECT_EQ(flipped, right + wrong) << line;
    EXPECT_LE(eroded + phantom, wrong) << line;
    if (f[2] == "1") {
      ++merged_rows;
      EXPECT_GT(flipped, 0) << line;
      EXPECT_EQ(f[23].rfind("accepted", 0), 0u) << line;
    } else {
      EXPECT_EQ(flipped, 0) << line;
    }
    // Ground-truth pose errors were found for the episode's scans (-1 would mean none).
    EXPECT_GE(std::stod(f[14]), 0.0) << line;
    EXPECT_GE(std::stod(f[16]), 0.0) << line;
  }
  std::printf("audit: %llu rows, %d of them merges\n", static_cast<unsigned long long>(rows),
              merged_rows);
  EXPECT_EQ(rows, g_audit.jobs_run);
  EXPECT_EQ(csv.back(), '\n');
  // The cross-check judged with the laser's true rays scores the same changes.
  ASSERT_EQ(rr.robots.size(), 2u);
  for (const RobotRunResult& x : rr.robots) {
    std::printf("%s: scored %d, mapped %d, with laser-observed cells %d\n", x.name.c_str(),
                x.changes_scored, x.changes_mapped, x.changes_mapped_laser_observed);
    EXPECT_LE(x.changes_mapped_laser_observed, x.changes_scored);
  }
  EXPECT_GT(rr.robots[0].changes_mapped_laser_observed, 0);
  // The wander robot keeps no audit: no file for it.
  EXPECT_FALSE(std::filesystem::exists(out + "/audit_" + name1 + ".csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/robot_" + name1 + ".csv"));
}

TEST(BrainFactoryTest, UnknownBrainAndBlockedStartAreErrors) {
  Scenario sc = shortScenario();
  sc.robots[0].brain = "no_such_brain";
  RunnerOptions opt;
  opt.progress = false;
  auto s = runOnce(sc, 1, outDir("bad_brain"), opt, nullptr, nullptr);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("no_such_brain"), std::string::npos);
  EXPECT_NE(s.message().find("wander"), std::string::npos);
  sc = shortScenario();
  sc.robots[1].start = {10.0, 10.0, 0.0};  // inside a storage block
  s = runOnce(sc, 1, outDir("bad_start"), opt, nullptr, nullptr);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("obstacle"), std::string::npos);
}

}  // namespace
}  // namespace deltamap::sim
