#include <gtest/gtest.h>

#include "daemon/config/daemon_config.h"
#include "daemon/config/delta_mapper_config.h"
#include "daemon/config/hal_config.h"

namespace deltamap::daemon {
namespace {

TEST(DeltaMapperConfigTest, EmptySectionKeepsDefaults) {
  core::DeltaMapperOptions o;
  ASSERT_TRUE(readDeltaMapperOptions(YAML::Node(), "x.yaml", &o).isOk());
  EXPECT_EQ(o.tile_size_cells, core::DeltaMapperOptions().tile_size_cells);
}

TEST(DeltaMapperConfigTest, ReadsNestedValues) {
  core::DeltaMapperOptions o;
  const YAML::Node n = YAML::Load(
      "time_map: {forgetting_time_s: 120}\n"
      "tracker: {T_robot_laser: [0.16, 0, 0], beam_stride: 3}\n"
      "change_detector: {q_on: 0.05, q_off: 0.02}\n"
      "grid: {hit_delta: 90}\n"
      "local_delta_mapping: {min_overlap_cells: 500}\n"
      "delta_mapping_enabled: false\n");
  const auto s = readDeltaMapperOptions(n, "x.yaml", &o);
  ASSERT_TRUE(s.isOk()) << s.toString();
  EXPECT_DOUBLE_EQ(o.time_map.forgetting_time_s, 120.0);
  EXPECT_DOUBLE_EQ(o.tracker.T_robot_laser.x_m, 0.16);
  EXPECT_EQ(o.tracker.beam_stride, 3);
  EXPECT_DOUBLE_EQ(o.change.q_on, 0.05);
  EXPECT_EQ(o.grid.hit_delta, 90);
  EXPECT_EQ(o.local.aligner.min_overlap_cells, 500);
  EXPECT_FALSE(o.delta_mapping_enabled);
}

TEST(DeltaMapperConfigTest, PrintedConfigReadsBackIdentically) {
  core::DeltaMapperOptions o;
  o.time_map.forgetting_time_s = 77.5;
  o.tracker.T_robot_laser = {0.1, -0.02, 0.01};
  o.accept_peer_maps = false;
  const std::string text = printDeltaMapperOptions(o);
  core::DeltaMapperOptions back;
  const auto s = readDeltaMapperOptions(YAML::Load(text), "printed", &back);
  ASSERT_TRUE(s.isOk()) << s.toString() << "\n" << text;
  EXPECT_EQ(printDeltaMapperOptions(back), text);
  EXPECT_DOUBLE_EQ(back.time_map.forgetting_time_s, 77.5);
  EXPECT_FALSE(back.accept_peer_maps);
}

TEST(DeltaMapperConfigTest, ErrorsNameFileAndKey) {
  struct Case {
    const char* yaml;
    const char* expect;
  } cases[] = {
      {"time_map: {forgeting_time_s: 1}", "time_map.forgeting_time_s: unknown key"},
      {"tracker: {beam_stride: two}", "tracker.beam_stride: expected an integer"},
      {"time_map: {forgetting_time_s: .nan}", "time_map.forgetting_time_s: must be a finite"},
      {"time_map: {initial_value: 3}", "time_map.initial_value: 3 is outside"},
      {"tracker: {T_robot_laser: [1, 2]}", "tracker.T_robot_laser: expected a pose"},
      {"tracker: 5", "tracker: expected a mapping"},
      {"change_detector: {q_on: 0.01, q_off: 0.02}", "q_off < q_on"},
      {"bogus: 1", "bogus: unknown key"},
  };
  for (const Case& c : cases) {
    core::DeltaMapperOptions o;
    const auto s = readDeltaMapperOptions(YAML::Load(c.yaml), "robot.yaml", &o);
    ASSERT_FALSE(s.isOk()) << c.yaml;
    EXPECT_NE(s.message().find("robot.yaml: "), std::string::npos) << s.message();
    EXPECT_NE(s.message().find(c.expect), std::string::npos) << s.message();
  }
}

TEST(HalConfigTest, ChoosesBackendsByConfiguration) {
  hal::HalConfig c;
  const auto s = readHalConfig(
      YAML::Load("{laser: serial, laser_port: /dev/ttyS3, laser_baud: 500000, "
                 "laser_resolution_deg: 0.5, base: lcm, robot_id: 4, channel_prefix: SIM}"),
      "r.yaml", &c);
  ASSERT_TRUE(s.isOk()) << s.toString();
  EXPECT_EQ(c.laser, hal::BackendKind::kSerial);
  EXPECT_EQ(c.base, hal::BackendKind::kLcm);
  EXPECT_EQ(c.laser_port, "/dev/ttyS3");
  EXPECT_EQ(c.lms200.baud, 500000);
  EXPECT_EQ(c.lms200.resolution_cdeg, 50);
  EXPECT_EQ(c.lcm.robot_id, 4);
  EXPECT_EQ(c.lcm.channel_prefix, "SIM");
}

TEST(HalConfigTest, RefusesBadBackendsAndRates) {
  const char* bad[] = {"{laser: usb}", "{laser_units: inch}", "{laser_baud: 1200}",
                       "{laser_resolution_deg: 0.25, laser_angle_deg: 180}", "{lasr: serial}"};
  for (const char* yaml : bad) {
    hal::HalConfig c;
    const auto s = readHalConfig(YAML::Load(yaml), "r.yaml", &c);
    EXPECT_FALSE(s.isOk()) << yaml;
    EXPECT_NE(s.message().find("r.yaml"), std::string::npos) << s.message();
  }
}

TEST(DaemonConfigTest, ReadsEverySectionResolvesPathsAndSharesTheRobotId) {
  DaemonConfig c;
  const YAML::Node n = YAML::Load(
      "robot_id: 4\nmap_file: maps/site.yaml\ninitial_pose: [1, 2, 0.5]\n"
      "hal: {laser: lcm, base: lcm}\n"
      "mapping: {time_map: {forgetting_time_s: 120}}\n"
      "motion: {enabled: false, scan_period_s: 0.02}\n"
      "loop: {scan_wait_ms: 40, laser_fault_after_ms: 400}\n"
      "exchange: {max_peers: 5}\n"
      "persistence: {snapshot_dir: snaps, output_dir: /abs/out, keep_snapshots: 7}\n");
  const core::Status s = readDaemonConfig(n, "r.yaml", "/etc/deltamapd", &c);
  ASSERT_TRUE(s.isOk()) << s.toString();
  EXPECT_EQ(c.robot_id, 4);
  EXPECT_EQ(c.hal.lcm.robot_id, 4);  // the HAL serves this robot unless hal.robot_id says
  EXPECT_EQ(c.exchange.robot_id, 4);
  EXPECT_EQ(c.map_file, "/etc/deltamapd/maps/site.yaml");
  EXPECT_EQ(c.persistence.snapshot_dir, "/etc/deltamapd/snaps");
  EXPECT_EQ(c.persistence.output_dir, "/abs/out");
  EXPECT_EQ(c.hal.laser, hal::BackendKind::kLcm);
  EXPECT_DOUBLE_EQ(c.mapping.time_map.forgetting_time_s, 120.0);
  EXPECT_FALSE(c.motion.enabled);
  EXPECT_DOUBLE_EQ(c.motion.wander.scan_period_s, 0.02);
  EXPECT_EQ(c.loop.scan_wait_ms, 40);
  EXPECT_EQ(c.exchange.max_peers, 5);
  EXPECT_EQ(c.persistence.keep_snapshots, 7);
  DaemonConfig other;
  ASSERT_TRUE(readDaemonConfig(YAML::Load("robot_id: 4\nmap_file: m.yaml\nhal: {robot_id: 9}\n"),
                               "r.yaml", "", &other)
                  .isOk());
  EXPECT_EQ(other.hal.lcm.robot_id, 9);
}

TEST(DaemonConfigTest, OverridesApplyInOrderCreateSectionsAndRefuseNonsense) {
  YAML::Node root = YAML::Load("robot_id: 1\nloop: {scan_wait_ms: 10}\n");
  ASSERT_TRUE(applyOverride("loop.scan_wait_ms=20", &root).isOk());
  ASSERT_TRUE(applyOverride("loop.scan_wait_ms=30", &root).isOk());
  ASSERT_TRUE(applyOverride("mapping.tracker.T_robot_laser=[0.2, 0, 0]", &root).isOk());
  ASSERT_TRUE(applyOverride("map_file=/m.yaml", &root).isOk());
  DaemonConfig c;
  ASSERT_TRUE(readDaemonConfig(root, "x", "", &c).isOk());
  EXPECT_EQ(c.loop.scan_wait_ms, 30);
  EXPECT_DOUBLE_EQ(c.mapping.tracker.T_robot_laser.x_m, 0.2);
  for (const char* bad : {"noequals", "=3", "a..b=1", "robot_id.x=1", "loop=[1"}) {
    YAML::Node r = YAML::Load("robot_id: 1\nloop: {scan_wait_ms: 10}\n");
    EXPECT_FALSE(applyOverride(bad, &r).isOk()) << bad;
  }
}

TEST(DaemonConfigTest, PrintedConfigReadsBackToTheSameText) {
  DaemonConfig c;
  c.map_file = "/m.yaml";
  c.robot_id = 12;
  c.exchange.robot_id = 12;
  c.hal.lcm.robot_id = 12;
  c.motion.wander.scan_period_s = 1.0 / 75.0;
  c.loop.pose_period_s = 0.05;
  c.persistence.snapshot_dir = "/var/snaps";
  const std::string text = printDaemonConfig(c);
  DaemonConfig back;
  ASSERT_TRUE(readDaemonConfig(YAML::Load(text), "printed", "", &back).isOk()) << text;
  EXPECT_EQ(printDaemonConfig(back), text);
  EXPECT_NEAR(back.motion.wander.scan_period_s, 1.0 / 75.0, 1e-15);
  EXPECT_EQ(back.persistence.snapshot_dir, "/var/snaps");
}

TEST(DaemonConfigTest, CoveragePolicyReadsTheTeamAndPrintsBack) {
  DaemonConfig c;
  EXPECT_EQ(c.motion.policy, MotionPolicy::kWander);  // the default changes nothing
  const YAML::Node n = YAML::Load(
      "robot_id: 2\nmap_file: m.yaml\n"
      "motion: {policy: coverage, coverage: {team: [1, 2, 3], start_s: 30, robot_radius_m: 0.3,"
      " epoch_interval_s: 8, goals_per_robot: 2}}\n");
  ASSERT_TRUE(readDaemonConfig(n, "r.yaml", "", &c).isOk());
  EXPECT_EQ(c.motion.policy, MotionPolicy::kCoverage);
  EXPECT_EQ(c.motion.coverage.auction.team_ids, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(c.motion.coverage.auction.self_id, 2);
  EXPECT_DOUBLE_EQ(c.motion.coverage_start_s, 30.0);
  EXPECT_DOUBLE_EQ(c.motion.coverage.follower.robot_radius_m, 0.3);  // one footprint
  EXPECT_GE(c.motion.coverage.planner.comfort_clearance_m,
            0.3 + c.motion.coverage.planner.safety_margin_m);
  EXPECT_DOUBLE_EQ(c.motion.coverage.auction.epoch_interval_s, 8.0);
  EXPECT_EQ(c.motion.coverage.goals.goals_per_robot, 2);
  const std::string text = printDaemonConfig(c);
  EXPECT_NE(text.find("policy: coverage"), std::string::npos) << text;
  EXPECT_NE(text.find("team: [1, 2, 3]"), std::string::npos) << text;
  DaemonConfig back;
  ASSERT_TRUE(readDaemonConfig(YAML::Load(text), "printed", "", &back).isOk()) << text;
  EXPECT_EQ(printDaemonConfig(back), text);
}

TEST(DaemonConfigTest, ErrorsNameTheFileAndTheKey) {
  struct Case {
    const char* yaml;
    const char* expect;
  } cases[] = {
      {"motion: {speed: 1}", "motion.speed: unknown key"},
      {"loop: {scan_wait_ms: 0}", "loop.scan_wait_ms: 0 is outside"},
      {"loop: {scan_wait_ms: 200, laser_fault_after_ms: 100}", "laser_fault_after_ms"},
      {"exchange: {max_peers: 0}", "exchange.max_peers: 0 is outside"},
      {"exchange: {digest_min_interval_s: 5, digest_max_interval_s: 1}", "digest_min_interval_s"},
      {"persistence: {keep_snapshots: 0}", "persistence.keep_snapshots: 0 is outside"},
      {"hal: {base: can}", "hal.base: unknown backend"},
      {"initial_pose: [1, 2]", "initial_pose: expected a pose"},
      {"max_map_cells: -1", "max_map_cells: -1 is outside"},
      {"motion: {policy: explore}", "motion.policy: 'explore' is not a policy"},
      {"motion: {policy: coverage, coverage: {team: [1, 2]}}",
       "motion.coverage.team must list this robot's id (0)"},
      {"motion: {coverage: {team: 3}}", "motion.coverage.team: expected a list of integers"},
      {"motion: {coverage: {team: [0, 300]}}", "motion.coverage.team: 300 is outside"},
      {"motion: {policy: coverage, coverage: {team: [0, 0]}}", "motion.coverage:"},
      {"motion: {coverage: {goals_per_robot: 0}}", "motion.coverage.goals_per_robot: 0 is outside"},
      {"motion: {coverage: {stride_m: 1}}", "motion.coverage.stride_m: unknown key"},
  };
  for (const Case& k : cases) {
    DaemonConfig c;
    const std::string yaml = std::string("map_file: m.yaml\n") + k.yaml;
    const core::Status s = readDaemonConfig(YAML::Load(yaml), "robot.yaml", "", &c);
    ASSERT_FALSE(s.isOk()) << k.yaml;
    EXPECT_EQ(s.message().rfind("robot.yaml: ", 0), 0u) << s.message();
    EXPECT_NE(s.message().find(k.expect), std::string::npos) << s.message();
  }
}

}  // namespace
}  // namespace deltamap::daemon
