#pragma once

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "deltamap/laser_scan_t.hpp"
#include "deltamap/odometry_t.hpp"
#include "deltamap/pose_t.hpp"
#include "deltamap/sim_clock_t.hpp"
#include "deltamap/velocity_command_t.hpp"
#include "hal/interfaces/clock.h"
#include "hal/lcm/lcm_link.h"
#include "hal/serial/pty.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/devices/lms200_emulator.h"
#include "simulator/devices/p2os_emulator.h"
#include "simulator/world_server/team_world.h"
#include "simulator/world_server/truth_tiles.h"

namespace deltamap::sim {

// Serial mode: robot `robot`'s laser cable pulled from start_s to end_s (simulated = wall
// seconds): its LMS200 emulator and pty close, and at end_s a new one (a fresh pty, the laser
// as after power-up) appears behind the same <serial_dir>/<robot>-laser link.
struct LaserOutage {
  std::string robot;
  double start_s = 0.0;
  double end_s = 0.0;
};

// How the world server runs and serves the team (the scenario says what is simulated).
struct WorldServerOptions {
  double speed = 1.0;            // simulated seconds per wall second (serial mode: exactly 1)
  double duration_s = 0.0;       // simulated seconds to run; 0: until stopped
  std::string prefix = "SIM";    // LCM channels <prefix>_R<id>_SCAN/ODOM/CMD_VEL, <prefix>_CLOCK
  int first_robot_id = 1;        // scenario robot i is served as robot id first_robot_id + i
  double clock_period_s = 0.01;  // simulated time between sim_clock_t messages
  bool serial = false;           // serve LMS200 / P2OS emulators on ptys instead of LCM
  std::string serial_dir;        // serial mode: symlinks <dir>/<robot>-laser, <dir>/<robot>-base
  std::vector<LaserOutage> laser_outages;  // serial mode: pulled laser cables
  std::string out_dir;                     // ground-truth outputs (empty: none)
  // LCM mode: publish the simulator-only truth channels (truth_channels.h) for monitors.
  bool publish_truth = true;
  double truth_refresh_period_s = 5.0;  // simulated seconds between whole-truth tile refreshes
  bool progress = false;                // progress line on stderr
  // Wall seconds between progress lines; 0: 0.5 s on a terminal (one line, redrawn), else 10 s.
  double progress_period_s = 0.0;
  // Wall-clock lag beyond which the pacer stops trying to catch up (the time is counted as
  // slipped and the achieved real-time multiple reports it).
  double max_lag_s = 0.25;
  core::Status validate() const;
};

// Health of one robot's command link (CMD_VEL).
struct CommandStats {
  hal::LcmLinkStats link;            // received / accepted / data_loss / invalid / stale / lost
  std::uint64_t wrong_target = 0;    // target_id is another robot
  std::uint64_t watchdog_stops = 0;  // the robot was stopped because commands stopped
};

// Figures of a run so far.
struct WorldServerStats {
  double simulated_s = 0.0;
  double wall_s = 0.0;
  double achieved_speed = 0.0;  // simulated_s / wall_s
  double slipped_s = 0.0;       // wall seconds the pacer gave up on (machine too slow)
  std::uint64_t steps = 0;
  std::uint64_t scans_published = 0;     // serial mode: scans handed to the LMS200 emulators
  std::uint64_t odometry_published = 0;  // serial mode: SIPs the P2OS emulators sent
  std::uint64_t clock_published = 0;
  std::uint64_t truth_poses_published = 0;  // <prefix>_R<id>_TRUTH
  std::uint64_t truth_tile_batches = 0;     // <prefix>_TRUTH_TILES
  std::uint64_t truth_tile_bytes = 0;       // their encoded bytes
  std::uint64_t publish_errors = 0;
  std::uint64_t laser_unplugs = 0;  // serial mode: laser outages begun
  std::uint64_t laser_replugs = 0;  // ... and ended
  int changes = 0;
};

// The P2OS emulator's motion model for one simulated robot: commanded wheel speeds go to the
// world server's CVODE base; the reported "world" pose is the robot's firmware odometry (its
// odometry frame, so the SIP drifts as the scenario's encoders make it, as a real P2OS does);
// wheel speeds carry the base's v, w (in the geometry of P2OS's DiffConvFactor), stall its flag.
// The world server steps the physics on its own thread, so advance() does nothing. Thread-safe.
class WorldMotionModel final : public P2osMotionModel {
 public:
  void setWheelSpeeds(double left_mps, double right_mps) override;
  void advance(double dt_s) override;
  core::Pose2 pose() const override;
  void wheelSpeeds(double* left_mps, double* right_mps) const override;
  bool stalled() const override;
  // World side: the newest commanded wheel speeds.
  void commandedWheelSpeeds(double* left_mps, double* right_mps) const;
  // World side: the state after a physics step (odometry_pose: firmware odometry).
  void update(const core::Pose2& odometry_pose, double left_mps, double right_mps, bool stalled);

 private:
  mutable std::mutex mutex_;
  core::Pose2 pose_;
  double cmd_left_mps_ = 0.0, cmd_right_mps_ = 0.0;
  double left_mps_ = 0.0, right_mps_ = 0.0;
  bool stalled_ = false;
};

// The LMS200 emulator's range source for one simulated robot: the newest scan the world
// server simulated (scenario laser.rate_hz), resampled at the beam angles the emulator's
// variant asks for (nearest simulated beam). Thread-safe.
class WorldRangeSource final : public Lms200RangeSource {
 public:
  void ranges(core::TimestampUs t, double angle_min_rad, double angle_increment_rad, int count,
              float* ranges_m) override;
  // World side: a new simulated scan.
  void update(const core::Scan& scan);

 private:
  std::mutex mutex_;
  core::Scan scan_;
};

// The world server (issue #4): simulates the team of a scenario (TeamWorld) and serves each
// robot's HAL either over LCM (laser_scan_t, odometry_t stamped on the robot's simulated clock,
// velocity_command_t in with a simulated-time watchdog, sim_clock_t for LcmClock) or, in serial
// mode, through byte-exact LMS200 / P2OS emulators on ptys, so unchanged daemons run against
// it. In LCM mode it also publishes the ground truth a monitor scores the team against
// (truth_channels.h): each robot's true pose per scan, and the true map as tiles (the changed
// ones at each forklift change, all of them every truth refresh period). run() paces simulated
// time at `speed` times wall time; stepOnce() is the lockstep step.
class WorldServer {
 public:
  // lcm is required for LCM mode (it must outlive the server; its handle loop is the caller's,
  // e.g. hal::LcmHandleThread, and the CMD_VEL callbacks run there) and ignored in serial mode.
  static core::Result<std::unique_ptr<WorldServer>> create(const Scenario& scenario,
                                                           std::uint64_t seed,
                                                           const WorldServerOptions& options,
                                                           ::lcm::LCM* lcm);
  ~WorldServer();
  WorldServer(const WorldServer&) = delete;
  WorldServer& operator=(const WorldServer&) = delete;

  // Serves in real time (times speed) until duration_s of simulated time or until *stop turns
  // true, then writes the outputs (out_dir). Call from one thread only.
  core::Status run(const std::atomic<bool>* stop);
  // One physics step without pacing: commands in, physics, forklift, clock, odometry, scans out.
  void stepOnce();
  // Writes the ground-truth outputs into out_dir (no-op when empty): world_truth.yaml/.pgm (now)
  // and changes.csv (the forklift's log). world_initial.yaml/.pgm (the world at t = 0, the
  // robots' prior map) is written by create(), and the per-robot robot_<name>_truth.csv rows
  // while running.
  core::Status writeOutputs();

  int robotCount() const { return team_->robotCount(); }
  int robotId(int i) const { return options_.first_robot_id + i; }
  const std::string& robotName(int i) const { return team_->robot(i).spec.name; }
  // Robot i's ground-truth pose after the last step (any thread).
  core::Pose2 truePose(int i) const;
  // Simulated time after the last step (any thread).
  core::TimestampUs simulationTimeUs() const { return sim_us_.load(std::memory_order_acquire); }
  CommandStats commandStats(int i) const;
  WorldServerStats stats() const;
  // Serial mode: the pty slave paths of robot i's laser and base (what a driver opens).
  std::string laserPort(int i) const;
  std::string basePort(int i) const;
  // The simulated team (only from the thread that steps).
  const TeamWorld& team() const { return *team_; }

 private:
  struct Robot;
  WorldServer(const WorldServerOptions& options, std::unique_ptr<TeamWorld> team, ::lcm::LCM* lcm);
  core::Status setUp();
  core::Status startSerial();
  core::Status plugLaser(Robot* r);
  void applyLaserOutages();
  core::Status openOutputs();
  void applyCommands();
  void publishClock(float real_time_factor);
  void serveRobot(int i);
  void record();
  static void onCommand(void* robot, const std::uint8_t* data, std::size_t size);
  void printProgress(bool final);

  const WorldServerOptions options_;
  std::unique_ptr<TeamWorld> team_;
  ::lcm::LCM* lcm_;
  std::vector<std::unique_ptr<Robot>> robots_;
  std::unique_ptr<hal::RawPublisher> clock_publisher_;
  std::unique_ptr<TruthTilePublisher> truth_tiles_;  // null unless LCM mode and publish_truth
  std::int64_t truth_refresh_every_ = 1;
  std::uint64_t truth_errors_seen_ = 0;
  std::vector<int> outage_robot_;  // laser_outages[k]'s robot index
  deltamap::sim_clock_t clock_message_{};
  core::Scan scan_;
  std::int64_t clock_every_ = 1;
  std::int64_t record_every_ = 1;
  std::int64_t total_steps_ = 0;  // 0: unbounded
  float real_time_factor_ = 1.0f;
  std::atomic<core::TimestampUs> sim_us_{0};
  mutable std::mutex poses_mutex_;
  std::vector<core::Pose2> poses_;  // guarded by poses_mutex_
  WorldServerStats stats_;          // guarded by poses_mutex_ (written by the stepping thread)
  // What one step published, counted without a lock by the stepping thread and folded into
  // stats_ under poses_mutex_ at the end of the step.
  struct StepCounts {
    std::uint64_t clock = 0, scans = 0, odometry = 0, truth = 0, errors = 0;
  } step_counts_;
  hal::SteadyClock wall_;  // pacing, progress and the serial emulators only
  core::TimestampUs wall_start_us_ = 0;
  core::TimestampUs last_progress_us_ = 0;
  bool tty_ = false;
};

}  // namespace deltamap::sim
