#include "tests/team/team_run.h"

#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "deltamap/map_tiles_t.hpp"
#include "hal/files/ros_map.h"

namespace deltamap::team {
namespace {

using core::Status;

const std::string kBin = std::string(DELTAMAP_BINARY_DIR) + "/bin";

std::int64_t wallUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void onAnyMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
  auto* deliver = static_cast<std::function<void(const char*, const lcm_recv_buf_t*)>*>(user);
  (*deliver)(channel, rbuf);
}

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

}  // namespace

core::Result<std::unique_ptr<TeamRun>> TeamRun::start(const TeamRunOptions& options,
                                                      const std::string& dir) {
  auto scenario = sim::loadScenarioFile(options.scenario_path);
  if (!scenario) return scenario.status();
  std::unique_ptr<TeamRun> run(new TeamRun(options, dir));
  run->scenario_ = *scenario;
  const int n = static_cast<int>(scenario->robots.size());
  auto netns = NetnsTeam::create(n, dir);
  if (!netns) return netns.status();
  run->netns_ = std::move(*netns);

  // The monitor first, so it hears everything from the first message on.
  tools::TeamMonitorOptions monitor_options;
  monitor_options.mirror.request_missing = options.monitor_requests;
  monitor_options.acceptance_period_s = 30.0;
  auto monitor = tools::TeamMonitor::create(monitor_options);
  if (!monitor) return monitor.status();
  run->monitor_ = std::move(*monitor);
  run->lcm_ = std::make_unique<::lcm::LCM>(kLcmUrl);
  if (!run->lcm_->good()) return Status(core::StatusCode::kUnavailable, "monitor: no LCM");
  run->thread_ = std::thread([r = run.get()] { r->monitorLoop(); });

  const std::string world_dir = dir + "/world";
  std::vector<std::string> world_argv = {kBin + "/deltamap-world",
                                         options.scenario_path,
                                         "--speed",
                                         options.serial ? "1" : number(options.speed),
                                         "--duration",
                                         "0",
                                         "--lcm-url",
                                         kLcmUrl,
                                         "--out",
                                         world_dir,
                                         "--progress-period",
                                         "10"};
  if (options.serial) {
    world_argv.insert(world_argv.end(), {"--serial", "--serial-dir", dir + "/dev"});
  }
  world_argv.insert(world_argv.end(), options.world_args.begin(), options.world_args.end());
  auto world = run->netns_->spawn(-1, "world", world_argv);
  if (!world) return world.status();
  run->world_ = std::move(*world);
  const std::string prior_path = world_dir + "/world_initial.yaml";
  for (int i = 0; i < 300 && !std::filesystem::exists(prior_path); ++i) {
    if (!run->world_->running()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  auto prior = hal::loadRosMap(prior_path);
  if (!prior) {
    return Status(core::StatusCode::kUnavailable,
                  "no prior map from the world server: " + run->world_->logTail());
  }
  run->prior_.geometry = prior->geometry;
  run->prior_.cells.resize(prior->cells.size());
  for (std::size_t i = 0; i < prior->cells.size(); ++i) {
    const int v = prior->cells[i];
    run->prior_.cells[i] = static_cast<std::uint8_t>(v < 0     ? core::CellState::kUnknown
                                                     : v >= 50 ? core::CellState::kOccupied
                                                               : core::CellState::kFree);
  }
  run->daemons_.resize(static_cast<std::size_t>(n));
  run->daemon_starts_.assign(static_cast<std::size_t>(n), 0);
  for (int k = 0; k < n; ++k) {
    if (Status s = run->startDaemon(k); !s) return s;
  }
  return run;
}

TeamRun::~TeamRun() {
  for (auto& d : daemons_) d.reset();
  world_.reset();
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

Status TeamRun::startDaemon(int k, const std::vector<std::string>& extra_sets) {
  const sim::RobotSpec& spec = scenario_.robots[static_cast<std::size_t>(k)];
  const std::string robot_dir = dir_ + "/" + spec.name;
  std::vector<std::string> argv = {kBin + "/deltamapd",
                                   options_.daemon_config,
                                   "--robot-id",
                                   std::to_string(k + 1),
                                   "--map",
                                   dir_ + "/world/world_initial.yaml",
                                   "--initial-pose",
                                   number(spec.start.x_m),
                                   number(spec.start.y_m),
                                   number(spec.start.theta_rad),
                                   "--lcm-url",
                                   kLcmUrl,
                                   "--snapshot-dir",
                                   robot_dir + "/snapshots",
                                   "--output-dir",
                                   robot_dir + "/out"};
  if (options_.serial) {
    for (const std::string& set : {std::string("hal.laser=serial"), std::string("hal.base=serial"),
                                   "hal.laser_port=" + dir_ + "/dev/" + spec.name + "-laser",
                                   "hal.base_port=" + dir_ + "/dev/" + spec.name + "-base"}) {
      argv.push_back("--set");
      argv.push_back(set);
    }
  }
  if (options_.snapshot_period_s > 0.0) {
    argv.push_back("--set");
    argv.push_back("persistence.snapshot_period_s=" + number(options_.snapshot_period_s));
  }
  for (const std::string& s : options_.daemon_sets) {
    argv.push_back("--set");
    argv.push_back(s);
  }
  for (const std::string& s : extra_sets) {
    argv.push_back("--set");
    argv.push_back(s);
  }
  ++daemon_starts_[static_cast<std::size_t>(k)];
  auto p = netns_->spawn(k, "deltamapd-" + spec.name, argv);
  if (!p) return p.status();
  daemons_[static_cast<std::size_t>(k)] = std::move(*p);
  return Status::ok();
}

bool TeamRun::killDaemon(int k, int sig, int timeout_ms) {
  std::unique_ptr<Process>& d = daemons_[static_cast<std::size_t>(k)];
  if (!d) return true;
  d->signal(sig);
  if (!d->wait(timeout_ms)) return false;
  d.reset();
  return true;
}

std::string TeamRun::daemonLog(int k) const {
  std::ifstream in(dir_ + "/deltamapd-" + scenario_.robots[static_cast<std::size_t>(k)].name +
                   ".log");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool TeamRun::stopAll(std::string* why) {
  bool ok = true;
  for (auto& d : daemons_) {
    if (d) d->signal(SIGTERM);
  }
  for (auto& d : daemons_) {
    if (!d) continue;
    int status = 0;
    if (!d->wait(60000, &status)) {
      *why += d->name() + " did not exit within 60 s of SIGTERM; ";
      ok = false;
    } else if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      *why += d->name() + " exited with status " + std::to_string(status) + "; ";
      ok = false;
    }
  }
  if (world_) {
    world_->signal(SIGTERM);
    int status = 0;
    if (!world_->wait(60000, &status) || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      *why += "the world server did not stop cleanly; ";
      ok = false;
    }
  }
  return ok;
}

void TeamRun::monitorLoop() {
  std::function<void(const char*, const lcm_recv_buf_t*)> deliver =
      [this](const char* channel, const lcm_recv_buf_t* rbuf) {
        std::lock_guard<std::mutex> lock(mutex_);
        monitor_->onMessage(channel, static_cast<const std::uint8_t*>(rbuf->data), rbuf->data_size,
                            wallUs());
      };
  lcm_subscription_t* subscription =
      lcm_subscribe(lcm_->getUnderlyingLCM(), ".*", &onAnyMessage, &deliver);
  while (!stop_.load()) {
    lcm_->handleTimeout(20);
    std::lock_guard<std::mutex> lock(mutex_);
    monitor_->poll(wallUs());
    daemon::OutgoingMessage out;
    while (monitor_->pop(&out)) {
      lcm_->publish(out.channel_name, out.data, static_cast<unsigned>(out.size));
    }
  }
  lcm_unsubscribe(lcm_->getUnderlyingLCM(), subscription);
}

bool TeamRun::waitUntil(const std::function<bool(tools::TeamMonitor&)>& cond, double timeout_s,
                        int poll_ms) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::milliseconds(static_cast<std::int64_t>(timeout_s * 1000));
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (cond(*monitor_)) return true;
    }
    if (std::chrono::steady_clock::now() >= end) return false;
    if (world_ && !world_->running()) return false;
    for (auto& d : daemons_) {
      if (d && !d->running()) return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
  }
}

core::CellWindow TeamRun::windowOf(double x_m, double y_m, double w_m, double h_m, int ring) const {
  const core::GridGeometry& g = prior_.geometry;
  const core::CellIndex a = g.worldToCell(x_m + 1e-6, y_m + 1e-6);
  const core::CellIndex b = g.worldToCell(x_m + w_m - 1e-6, y_m + h_m - 1e-6);
  core::CellWindow w{a.cx - ring, a.cy - ring, b.cx + 1 + ring, b.cy + 1 + ring};
  w.x0 = std::max(0, w.x0);
  w.y0 = std::max(0, w.y0);
  w.x1 = std::min(g.width(), w.x1);
  w.y1 = std::min(g.height(), w.y1);
  return w;
}

std::string TeamRun::logs() const {
  std::string all;
  if (world_) all += "--- " + world_->name() + "\n" + world_->logTail(2000) + "\n";
  for (const auto& d : daemons_) {
    if (d) all += "--- " + d->name() + "\n" + d->logTail(3000) + "\n";
  }
  return all;
}

void TeamRun::publish(const std::string& channel, const std::vector<std::uint8_t>& bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  lcm_->publish(channel, bytes.data(), static_cast<unsigned>(bytes.size()));
}

// ---------------------------------------------------------------------------------------------
bool ChangeReach::heldByAll() const {
  if (!mirrored || changed_cells == 0) return false;
  for (int d : differing) {
    if (d != 0) return false;
  }
  return true;
}

ChangeReach changeReach(const tools::TeamMonitor& monitor, const core::TriStateGrid& prior,
                        const core::CellWindow& window, int source_id, int robots) {
  ChangeReach reach;
  // The mirrored cells (map_tiles_t codes) of every robot, read in the window only: cheap
  // enough to poll every few milliseconds.
  std::vector<const daemon::MirroredMap*> maps(static_cast<std::size_t>(robots), nullptr);
  for (int id = 1; id <= robots; ++id) {
    const daemon::MirroredMap* m = monitor.mirror().findSender(id);
    if (m == nullptr || m->cells.empty() || !m->geometry.sameAs(prior.geometry)) return reach;
    maps[static_cast<std::size_t>(id - 1)] = m;
  }
  reach.mirrored = true;
  auto state = [](std::uint8_t code) {
    return static_cast<std::uint8_t>(
        code == deltamap::map_tiles_t::CELL_OCCUPIED ? core::CellState::kOccupied
        : code == deltamap::map_tiles_t::CELL_FREE   ? core::CellState::kFree
                                                     : core::CellState::kUnknown);
  };
  const daemon::MirroredMap& source = *maps[static_cast<std::size_t>(source_id - 1)];
  const core::TriStateGrid* truth =
      monitor.truth().hasGeometry() && monitor.truth().grid().geometry.sameAs(prior.geometry)
          ? &monitor.truth().grid()
          : nullptr;
  reach.differing.assign(static_cast<std::size_t>(robots), 0);
  for (int cy = window.y0; cy < window.y1; ++cy) {
    for (int cx = window.x0; cx < window.x1; ++cx) {
      const std::int64_t i = prior.geometry.linear({cx, cy});
      const std::uint8_t s = state(source.cells[i]);
      if (s != prior.cells[i]) {
        ++reach.changed_cells;
        if (truth != nullptr && truth->cells[i] == s) ++reach.changed_agree_truth;
      }
      for (int id = 1; id <= robots; ++id) {
        if (maps[static_cast<std::size_t>(id - 1)]->cells[i] != source.cells[i]) {
          ++reach.differing[static_cast<std::size_t>(id - 1)];
        }
      }
    }
  }
  return reach;
}

}  // namespace deltamap::team
