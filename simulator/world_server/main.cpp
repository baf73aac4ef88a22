// deltamap-world: simulates a scenario's team (world, forklift, CVODE bases, encoders, lasers)
// and serves each robot's HAL over LCM, or with --serial through byte-exact LMS200 / P2OS
// emulators on ptys, so unchanged daemons and tools run against it. SIGINT / SIGTERM stop it
// cleanly (outputs written).

#include <signal.h>
#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "hal/lcm/channels.h"
#include "hal/lcm/lcm_handle_thread.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/world_server/truth_channels.h"
#include "simulator/world_server/world_server.h"

namespace {

std::atomic<bool> g_stop{false};

void onSignal(int) { g_stop.store(true); }

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{
      "deltamap-world: the simulated team of a scenario, each robot's HAL served over LCM\n"
      "(<prefix>_R<id>_SCAN / _ODOM / _CMD_VEL, <prefix>_CLOCK; robot i of the scenario is id\n"
      "first-id + i) or, with --serial, through LMS200 and P2OS emulators on ptys. Over LCM\n"
      "robots see simulated time only (stamps on their simulated clocks, sim_clock_t for\n"
      "LcmClock), at --speed times real time. --serial runs in real time (the emulators run on\n"
      "the wall clock), so --speed must be 1 there."};
  std::string scenario_path;
  double speed = 1.0;
  double duration_s = -1.0;
  std::uint64_t seed = 0;
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";
  sim::WorldServerOptions options;
  bool quiet = false;
  app.add_option("scenario", scenario_path, "scenario YAML (deltamap-sim's format; brains ignored)")
      ->required();
  app.add_option("--speed", speed, "simulated seconds per wall second (real-time multiple)")
      ->capture_default_str();
  app.add_option("--duration", duration_s,
                 "simulated seconds to run (default: the scenario's duration_s; 0: until signal)");
  auto* seed_option = app.add_option("--seed", seed, "world seed (default: the scenario's)");
  app.add_option("--lcm-url", lcm_url, "LCM provider URL")->capture_default_str();
  app.add_option("--prefix", options.prefix, "channel prefix")->capture_default_str();
  app.add_option("--first-id", options.first_robot_id, "robot id of the scenario's first robot")
      ->capture_default_str();
  app.add_option("--clock-period", options.clock_period_s,
                 "simulated seconds between sim_clock_t messages")
      ->capture_default_str();
  app.add_flag("--serial", options.serial,
               "serve LMS200 / P2OS emulators on ptys instead of LCM (real time)");
  app.add_option("--serial-dir", options.serial_dir,
                 "with --serial: symlinks <dir>/<robot>-laser and <dir>/<robot>-base to the ptys");
  std::vector<std::string> outages;
  app.add_option("--laser-outage", outages,
                 "with --serial: NAME:START:END pulls robot NAME's laser cable (its pty closes) "
                 "from START to END seconds; then a new laser appears behind the same link")
      ->take_all();
  app.add_option("--out", options.out_dir,
                 "write world_initial.yaml (the world at t = 0, the robots' prior map: at "
                 "start), and at the end world_truth.yaml (ROS map; deltamap-map png makes a "
                 "picture), changes.csv (forklift log) and robot_<name>_truth.csv here");
  bool no_truth = false;
  app.add_flag("--no-truth", no_truth,
               "do not publish the simulator-only truth channels (<prefix>_R<id>_TRUTH: true "
               "pose per scan; <prefix>_TRUTH_TILES: the ground-truth map) that monitors such "
               "as deltamap-view score the team against");
  app.add_option("--truth-refresh", options.truth_refresh_period_s,
                 "simulated seconds between whole ground-truth map refreshes on "
                 "<prefix>_TRUTH_TILES (changed tiles go out at once)")
      ->capture_default_str();
  app.add_option("--progress-period", options.progress_period_s,
                 "wall seconds between progress lines (0: 0.5 on a terminal, else 10)")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress line on stderr");
  CLI11_PARSE(app, argc, argv);

  auto scenario = sim::loadScenarioFile(scenario_path);
  if (!scenario) {
    std::fprintf(stderr, "deltamap-world: %s\n", scenario.status().message().c_str());
    return 1;
  }
  for (const std::string& o : outages) {
    sim::LaserOutage outage;
    const std::size_t a = o.find(':');
    const std::size_t b = a == std::string::npos ? a : o.find(':', a + 1);
    try {
      if (b == std::string::npos) throw std::invalid_argument(o);
      outage.robot = o.substr(0, a);
      outage.start_s = std::stod(o.substr(a + 1, b - a - 1));
      outage.end_s = std::stod(o.substr(b + 1));
    } catch (const std::exception&) {
      std::fprintf(stderr, "deltamap-world: --laser-outage %s: expected NAME:START:END\n",
                   o.c_str());
      return 2;
    }
    options.laser_outages.push_back(outage);
  }
  options.speed = speed;
  options.duration_s = duration_s < 0.0 ? scenario->duration_s : duration_s;
  options.progress = !quiet;
  options.publish_truth = !no_truth;
  if (options.serial && !options.serial_dir.empty() && options.out_dir == options.serial_dir) {
    std::fprintf(stderr, "deltamap-world: --out and --serial-dir must differ\n");
    return 1;
  }
  if (!options.serial && !options.serial_dir.empty()) {
    std::fprintf(stderr, "deltamap-world: --serial-dir needs --serial\n");
    return 1;
  }
  const std::uint64_t world_seed = seed_option->count() > 0 ? seed : scenario->seed;

  std::unique_ptr<::lcm::LCM> lcm;
  if (!options.serial) {
    lcm = std::make_unique<::lcm::LCM>(lcm_url);
    if (!lcm->good()) {
      std::fprintf(stderr, "deltamap-world: cannot open LCM at %s\n", lcm_url.c_str());
      return 1;
    }
  }
  auto server = sim::WorldServer::create(*scenario, world_seed, options, lcm.get());
  if (!server) {
    std::fprintf(stderr, "deltamap-world: %s\n", server.status().message().c_str());
    return 1;
  }
  sim::WorldServer& world = **server;
  std::printf("# deltamap-world: scenario %s, %d robots, seed %llu, %s\n", scenario->name.c_str(),
              world.robotCount(), static_cast<unsigned long long>(world_seed),
              options.serial ? "serial (real time)" : ("LCM " + lcm_url).c_str());
  for (int i = 0; i < world.robotCount(); ++i) {
    const std::string& name = world.robotName(i);
    if (options.serial) {
      std::printf(
          "%s laser %s%s%s\n", name.c_str(), world.laserPort(i).c_str(),
          options.serial_dir.empty() ? "" : " -> ",
          options.serial_dir.empty() ? "" : (options.serial_dir + "/" + name + "-laser").c_str());
      std::printf(
          "%s base %s%s%s\n", name.c_str(), world.basePort(i).c_str(),
          options.serial_dir.empty() ? "" : " -> ",
          options.serial_dir.empty() ? "" : (options.serial_dir + "/" + name + "-base").c_str());
    } else {
      std::printf("%s id %d: %s %s %s\n", name.c_str(), world.robotId(i),
                  hal::simRobotChannel(options.prefix, world.robotId(i), hal::kSimScan).c_str(),
                  hal::simRobotChannel(options.prefix, world.robotId(i), hal::kSimOdom).c_str(),
                  hal::simRobotChannel(options.prefix, world.robotId(i), hal::kSimCmdVel).c_str());
    }
  }
  if (!options.serial) std::printf("clock %s\n", hal::simClockChannel(options.prefix).c_str());
  if (!options.serial && options.publish_truth) {
    std::printf("truth %s (per robot id), %s\n",
                sim::simTruthPoseChannel(options.prefix, world.robotId(0)).c_str(),
                sim::simTruthTilesChannel(options.prefix).c_str());
  }
  std::fflush(stdout);

  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  core::Status status;
  {
    // CMD_VEL callbacks run on this thread; it stops before the server goes.
    std::unique_ptr<hal::LcmHandleThread> handler;
    if (lcm) handler = std::make_unique<hal::LcmHandleThread>(lcm.get());
    status = world.run(&g_stop);
  }
  const sim::WorldServerStats stats = world.stats();
  std::fprintf(stderr,
               "deltamap-world: %s after %.1f s simulated in %.1f s wall: %.1fx real time "
               "(asked %.1fx, slipped %.1f s); %llu scans, %llu odometry, %llu clock messages, "
               "%llu truth poses, %llu truth tile batches, %llu publish errors, %d forklift "
               "changes\n",
               g_stop.load() ? "stopped by signal" : "done", stats.simulated_s, stats.wall_s,
               stats.achieved_speed, options.speed, stats.slipped_s,
               static_cast<unsigned long long>(stats.scans_published),
               static_cast<unsigned long long>(stats.odometry_published),
               static_cast<unsigned long long>(stats.clock_published),
               static_cast<unsigned long long>(stats.truth_poses_published),
               static_cast<unsigned long long>(stats.truth_tile_batches),
               static_cast<unsigned long long>(stats.publish_errors), stats.changes);
  for (int i = 0; i < world.robotCount() && !options.serial; ++i) {
    const sim::CommandStats c = world.commandStats(i);
    std::fprintf(stderr,
                 "deltamap-world: %s commands: %llu accepted, %llu corrupt, %llu invalid, %llu "
                 "wrong target, %llu stale, %llu watchdog stops\n",
                 world.robotName(i).c_str(), static_cast<unsigned long long>(c.link.accepted),
                 static_cast<unsigned long long>(c.link.data_loss),
                 static_cast<unsigned long long>(c.link.invalid),
                 static_cast<unsigned long long>(c.wrong_target),
                 static_cast<unsigned long long>(c.link.stale),
                 static_cast<unsigned long long>(c.watchdog_stops));
  }
  if (!status) {
    std::fprintf(stderr, "deltamap-world: %s\n", status.message().c_str());
    return 1;
  }
  return 0;
}
