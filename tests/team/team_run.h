#pragma once

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"
#include "simulator/batch_runner/scenario.h"
#include "tests/team/netns_team.h"
#include "tools/deltamap_view/team_monitor.h"

// A whole team as separate processes for the multi-process tests: deltamap-world in the hub
// namespace, one deltamapd per robot namespace (NetnsTeam), and a TeamMonitor (deltamap-view's
// brain) in the test process listening in the hub, so tests see exactly what the robots send.
namespace deltamap::team {

struct TeamRunOptions {
  std::string scenario_path;             // the world server's scenario (robots, their start poses)
  std::string daemon_config;             // the config every deltamapd starts from
  double speed = 2.0;                    // world server: simulated seconds per wall second
  double snapshot_period_s = 0.0;        // > 0: persistence.snapshot_period_s of every daemon
  std::vector<std::string> daemon_sets;  // extra "--set key=value" of every daemon
  bool monitor_requests = true;          // the monitor's mirror asks for missing tiles
  // The world server with --serial (real time, speed 1): every daemon on the serial backend,
  // its laser and base the world server's LMS200 / P2OS emulators on ptys.
  bool serial = false;
  std::vector<std::string> world_args;  // extra deltamap-world arguments
};

class TeamRun {
 public:
  // Creates the namespaces (inside the private hub: call from runInPrivateNetns' child), the
  // world server, one daemon per scenario robot (robot k has id k + 1 and the scenario's start
  // pose), and the monitor. dir receives logs, snapshots and outputs.
  static core::Result<std::unique_ptr<TeamRun>> start(const TeamRunOptions& options,
                                                      const std::string& dir);
  ~TeamRun();  // SIGKILLs what is still running
  TeamRun(const TeamRun&) = delete;
  TeamRun& operator=(const TeamRun&) = delete;

  NetnsTeam& netns() { return *netns_; }
  int robots() const { return static_cast<int>(daemons_.size()); }
  const sim::Scenario& scenario() const { return scenario_; }
  const std::string& dir() const { return dir_; }

  // (Re)starts robot k's daemon in its namespace (same snapshot folder: a restart resumes).
  core::Status startDaemon(int k, const std::vector<std::string>& extra_sets = {});
  Process* daemon(int k) { return daemons_[static_cast<std::size_t>(k)].get(); }
  // Sends sig to robot k's daemon and waits (bounded) until it is gone; waitUntil() then stops
  // expecting it to run. False when it did not go within timeout_ms.
  bool killDaemon(int k, int sig, int timeout_ms = 30000);
  // The log of robot k's daemon (every start appended).
  std::string daemonLog(int k) const;
  Process* world() { return world_.get(); }
  // SIGTERM to every daemon, waits for them (bounded), then the world server; false when a
  // process did not exit 0 (message in *why).
  bool stopAll(std::string* why);

  // Runs f with the monitor locked (its thread keeps feeding it between calls).
  template <typename F>
  auto withMonitor(F&& f) {
    std::lock_guard<std::mutex> lock(mutex_);
    return f(*monitor_);
  }
  // Polls cond (monitor locked) every poll_ms of wall time until it holds or timeout_s of wall
  // time passed; true when it held. Fails fast when a daemon or the world server died.
  bool waitUntil(const std::function<bool(tools::TeamMonitor&)>& cond, double timeout_s,
                 int poll_ms = 100);
  // The world at t = 0 (the robots' prior map M0), as the world server wrote it.
  const core::TriStateGrid& prior() const { return prior_; }
  // Cell window of a world rectangle (x, y, w, h in metres) grown by `ring` cells.
  core::CellWindow windowOf(double x_m, double y_m, double w_m, double h_m, int ring) const;
  // Tails of every process's log (for failure messages).
  std::string logs() const;
  // Publishes raw bytes on a channel from the hub (hostile-message tests).
  void publish(const std::string& channel, const std::vector<std::uint8_t>& bytes);

 private:
  TeamRun(TeamRunOptions options, std::string dir) : options_(std::move(options)), dir_(dir) {}
  void monitorLoop();

  TeamRunOptions options_;
  std::string dir_;
  sim::Scenario scenario_;
  std::unique_ptr<NetnsTeam> netns_;
  std::unique_ptr<Process> world_;
  std::vector<std::unique_ptr<Process>> daemons_;
  std::vector<int> daemon_starts_;
  core::TriStateGrid prior_;
  std::unique_ptr<::lcm::LCM> lcm_;
  std::mutex mutex_;  // guards monitor_ and lcm_ publishing
  std::unique_ptr<tools::TeamMonitor> monitor_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// How far robot `source`'s change reached in the window: cells of source's map that differ from
// the prior, and per robot the cells of the window that differ from source's map.
struct ChangeReach {
  bool mirrored = false;        // every robot's map is mirrored
  int changed_cells = 0;        // source's cells that differ from the prior
  int changed_agree_truth = 0;  // ... of which agree with the ground truth now
  std::vector<int> differing;   // per robot id 1..n: cells differing from source's map
  bool heldByAll() const;       // changed_cells > 0 and no robot differs
};
ChangeReach changeReach(const tools::TeamMonitor& monitor, const core::TriStateGrid& prior,
                        const core::CellWindow& window, int source_id, int robots);

}  // namespace deltamap::team
