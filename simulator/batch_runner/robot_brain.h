#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "daemon/exchange/exchange_types.h"
#include "hal/interfaces/clock.h"
#include "simulator/batch_runner/scenario.h"

namespace deltamap::sim {

// How a brain sends messages to its team mates (the simulated network underneath).
class PeerLink {
 public:
  virtual ~PeerLink() = default;
  // Sends opaque bytes to one robot (by index); false when lost or refused.
  virtual bool send(int to, const std::uint8_t* data, std::size_t size) = 0;
  // Sends opaque bytes to every other robot; returns how many copies were queued.
  virtual int broadcast(const std::uint8_t* data, std::size_t size) = 0;
  // Publishes an encoded LCM message on a channel (e.g. "DELTAMAP_TILES") to every other
  // robot, as UDP multicast would; returns how many copies were queued. Receivers get it
  // through RobotBrain::onTeamMessage with the channel.
  virtual int publish(const char* /*channel*/, const std::uint8_t* data, std::size_t size) {
    return broadcast(data, size);
  }
};

// Everything a brain is given when it is created.
struct BrainContext {
  int robot_index = 0;
  int robot_count = 1;
  std::string robot_name;
  RobotRole role;
  // Pose of the odometry frame's origin in the world: robots start localized (paper §5), so
  // T_world_robot = T_world_odom ⊕ odometry.pose as long as odometry is exact.
  core::Pose2 T_world_odom;
  core::Pose2 T_robot_laser;  // laser mount
  // The map the robot starts with (M0: the ground truth at t = 0).
  const core::TriStateGrid* initial_map = nullptr;
  // The live ground truth, for audit records only (what a merge got right or wrong); a brain
  // must never let it steer a decision. Null outside the simulator.
  const core::TriStateGrid* truth = nullptr;
  // The robot's live ground-truth pose in the world, for audit records only (same rule).
  const core::Pose2* truth_pose = nullptr;
  core::TimeMapOptions time_map;
  std::uint64_t seed = 1;
  PeerLink* peers = nullptr;          // never null when created by the runner
  const hal::Clock* clock = nullptr;  // the robot's (simulated) local clock
  YAML::Node options;                 // the scenario's brain_options for this robot
};

// The seam between the batch runner and a robot's software: the runner feeds sensor data
// from the simulated HAL in, and reads the velocity command, pose estimate and maps out.
// WanderBrain is the starting policy; the Δ-mapping pipeline plugs in as another brain.
class RobotBrain {
 public:
  virtual ~RobotBrain() = default;
  // A laser scan (stamped on the robot's clock) with the latest odometry sample.
  virtual void onScan(const core::Scan& scan, const core::Odometry& odometry) = 0;
  // Every odometry sample (one per SIP cycle), before the scans of the same cycle.
  virtual void onOdometry(const core::Odometry& /*odometry*/) {}
  // A message from a team mate (robot index `from`).
  virtual void onPeerMessage(int /*from*/, const std::uint8_t* /*data*/, std::size_t /*size*/) {}
  // A message from a team mate with the channel it was published on (empty for opaque
  // bytes); by default handed to onPeerMessage.
  virtual void onTeamMessage(int from, const char* /*channel*/, const std::uint8_t* data,
                             std::size_t size) {
    onPeerMessage(from, data, size);
  }
  // The map exchange's counters when the brain runs one (bytes per channel, dispatches...),
  // for the run's summary; null otherwise.
  virtual const daemon::ExchangeCounters* exchangeCounters() const { return nullptr; }
  // Current estimate of T_world_robot.
  virtual core::Pose2 estimatedPose() const = 0;
  // The velocity the robot wants now.
  virtual void velocityCommand(double* v_mps, double* w_radps) = 0;
  // The robot's current map and time-map (null if it keeps none).
  virtual const core::OccupancyGrid* map() const { return nullptr; }
  virtual const core::TimeMap* timeMap() const { return nullptr; }
  // Told when the base reports a stall (wheels blocked).
  virtual void onStall() {}
  // Audit records of the run as CSV (header line first), written by the runner as
  // audit_<robot>.csv; empty when the brain keeps none.
  virtual std::string auditCsv() const { return std::string(); }
  // Further per-robot outputs as (file name, contents), written by the runner into the run's
  // folder at the end (e.g. coverage_<robot>.yaml); empty by default.
  virtual std::vector<std::pair<std::string, std::string>> extraOutputs() const { return {}; }
};

using BrainCreator =
    std::function<core::Result<std::unique_ptr<RobotBrain>>(const BrainContext& context)>;

// Creates brains by the name a scenario gives (robots[i].brain). Built-in: "wander".
class BrainFactory {
 public:
  // The factory with every built-in brain registered.
  static BrainFactory& instance();
  // Registers (or replaces) a brain type.
  void add(const std::string& name, BrainCreator creator);
  bool has(const std::string& name) const { return creators_.count(name) != 0; }
  // kNotFound naming the known brains when the name is unknown.
  core::Result<std::unique_ptr<RobotBrain>> create(const std::string& name,
                                                   const BrainContext& context) const;
  std::vector<std::string> names() const;

 private:
  BrainFactory();
  std::map<std::string, BrainCreator> creators_;
};

}  // namespace deltamap::sim
