#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "simulator/world/forklift_planner.h"
#include "simulator/world/world.h"

namespace deltamap::sim {

// How the fork-lift changes the world.
enum class ForkliftMode {
  kAuto,      // kBody for generated layouts and layouts that name a dock, else kTeleport
  kTeleport,  // the paper's virtual fork-lift: a slot changes on the spot, nothing drives there
  kBody,      // a vehicle with its load drives to the slot, every laser sees it, robots hit it
};

struct ForkliftOptions {
  double period_s = 60.0;    // one change every period (paper: 60 s test 1, 120 s test 2)
  double start_s = 60.0;     // time of the first change (kBody: of the first job)
  double clearance_m = 1.0;  // minimum distance between a changed slot and a robot's disk
  double robot_radius_m = 0.25;
  // Probability of adding (vs removing); negative: 1 - fill fraction of accessible slots,
  // which keeps the fill near one half in the long run.
  double add_probability = -1.0;
  ForkliftMode mode = ForkliftMode::kAuto;
  // kBody: the vehicle (docs/simulator.md says where these come from).
  ForkliftGeometry geometry;
  double speed_mps = 1.5;           // in aisles
  double approach_speed_mps = 0.5;  // driving into and out of a lane
  double turn_rate_radps = 1.0;     // turning on the spot
  double dwell_s = 6.0;             // at the slot: positioning, lifting or lowering the load
  double dock_dwell_s = 5.0;        // at the dock: taking or leaving a load
  double robot_margin_m = 0.2;      // stops when a robot's disk comes this near its footprint
  double max_wait_s = 30.0;         // gives a lane up when a robot blocks it this long
  core::Status validate() const;
};

// One ground-truth change of the map (logged for scoring).
struct MapChange {
  core::TimestampUs stamp_us = 0;
  int slot = -1;
  bool added = false;  // true: container placed, false: removed
  RectM area;
  int filled_after = 0;  // containers in the world after the change
};

// Position of a robot as the forklift sees it.
struct RobotDisk {
  double x_m = 0.0;
  double y_m = 0.0;
};

// A rectangle of the fork-lift's footprint, centred at (x, y), its length along theta.
struct OrientedBox {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;
  double half_length_m = 0.0;
  double half_width_m = 0.0;
};

// Counters of the fork-lift body.
struct ForkliftStats {
  std::uint64_t jobs = 0;         // jobs started
  std::uint64_t aborted = 0;      // given up (lane blocked by a robot, no path)
  std::uint64_t dock_visits = 0;  // loads fetched or dropped at the dock
  double distance_m = 0.0;        // driven by the footprint centre
  double waiting_s = 0.0;         // stopped for a robot
  std::uint64_t stops = 0;        // times it stopped for a robot
};

// The fork-lift of paper §5. kTeleport: every period it adds or removes one container at a
// slot no robot is near, and logs the change with its time. kBody: every period it is given
// a job (add or remove, at a slot it can reach through the slot's lane, no robot near); it
// fetches a load from (or leaves one at) its dock when the job needs, drives along the aisles
// (ForkliftPlanner paths) to the lane's approach pose, turns, drives in, dwells, and the world
// changes when it drops or picks up the load; then it backs out and takes the next job or
// parks at the dock. It stops while a robot is in its way. Its footprint (body and load) is in
// no map: the runners give it to every laser and to the robots' collision tests. Seeded, so
// runs are reproducible.
class Forklift {
 public:
  Forklift(const ForkliftOptions& options, std::uint64_t seed);

  // Chooses the mode for this world and, for kBody, builds the planner and the lanes and finds
  // the dock (the layout's, or one chosen away from the robots' start positions). Errors: a
  // dock that is not drivable or lies on a robot, no reachable slot. kTeleport needs nothing.
  core::Status prepare(const World& world, const std::vector<RobotDisk>& robots);

  // Advances to now_us (one physics step); returns true and fills *change when the world
  // changed (kTeleport: when a period has elapsed and a slot is clear of robots; kBody: when
  // the vehicle dropped or picked up a load).
  bool step(core::TimestampUs now_us, const std::vector<RobotDisk>& robots, World* world,
            MapChange* change);

  bool isBody() const { return body_; }
  // kBody: the footprint now, body first, then the load when carrying one; returns the count
  // (0 in kTeleport).
  int boxes(OrientedBox out[2]) const;
  // True when a disk of radius_m at (x, y) overlaps the footprint (never in kTeleport).
  bool overlapsDisk(double x_m, double y_m, double radius_m) const;
  // Footprint centre and heading (kBody).
  const core::Pose2& pose() const { return pose_; }
  bool loaded() const { return loaded_; }
  // What it is doing, for records ("parked", "driving", "entering", "dwelling", "leaving",
  // "at_dock").
  const char* phaseName() const;
  const core::Pose2& dock() const { return dock_; }
  const ForkliftPlanner* planner() const { return planner_.get(); }
  const ForkliftStats& stats() const { return stats_; }

  const std::vector<MapChange>& log() const { return log_; }
  std::uint64_t skipped() const { return skipped_; }
  const ForkliftOptions& options() const { return options_; }

 private:
  enum class Phase { kParked, kDriving, kTurning, kEntering, kDwelling, kLeaving, kAtDock };
  enum class Goal { kNone, kApproach, kDock, kPark };

  bool clearOfRobots(const RectM& area, const std::vector<RobotDisk>& robots) const;
  bool stepTeleport(core::TimestampUs now_us, const std::vector<RobotDisk>& robots, World* world,
                    MapChange* change);
  // kBody: picks the next job; false when no slot qualifies (counted as skipped).
  bool startJob(const std::vector<RobotDisk>& robots, const World& world);
  bool driveTo(double x_m, double y_m, Goal goal);
  int boxesAt(const core::Pose2& centre, bool loaded, OrientedBox out[2]) const;
  bool blockedAt(const core::Pose2& centre, const std::vector<RobotDisk>& robots) const;
  // Moves (or turns) towards a target if no robot is in the way; true when it moved.
  bool tryMove(const core::Pose2& next, const std::vector<RobotDisk>& robots, double dt_s);
  void finishAtSlot(core::TimestampUs now_us, World* world, MapChange* change);

  ForkliftOptions options_;
  std::mt19937_64 rng_;
  core::TimestampUs next_us_;
  std::vector<MapChange> log_;
  std::vector<int> candidates_;
  std::uint64_t skipped_ = 0;

  // kBody.
  bool body_ = false;
  std::unique_ptr<ForkliftPlanner> planner_;
  core::Pose2 dock_;
  core::Pose2 pose_;
  Phase phase_ = Phase::kParked;
  Goal goal_ = Goal::kNone;
  std::vector<PathPoint> path_;
  std::size_t path_index_ = 0;
  double target_heading_ = 0.0;
  double travelled_m_ = 0.0;  // along the lane (entering / leaving)
  double phase_s_ = 0.0;      // time in the current dwell
  double waited_s_ = 0.0;     // stopped for a robot in this phase
  int pending_jobs_ = 0;
  int job_slot_ = -1;
  bool job_add_ = false;
  bool loaded_ = false;
  bool stranded_ = false;                            // no way home from here (tried once per job)
  double load_along_m_ = 1.0, load_across_m_ = 1.0;  // load size along / across the forks
  core::TimestampUs last_us_ = 0;
  ForkliftStats stats_;
};

}  // namespace deltamap::sim
