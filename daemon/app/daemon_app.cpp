#include "daemon/app/daemon_app.h"

#include <unistd.h>

#include <cstdio>
#include <vector>

#include "core/merge/team_merge.h"
#include "hal/files/ros_map.h"

namespace deltamap::daemon {
namespace {

void logLine(int robot_id, const std::string& line) {
  std::fprintf(stderr, "deltamapd[r%d]: %s\n", robot_id, line.c_str());
}

core::Status configError(const std::string& message) { return core::invalidArgument(message); }

// Creates a folder if needed and checks it is writable.
core::Status writableFolder(const std::string& dir, const char* key) {
  if (auto s = makeFolders(dir); !s.isOk())
    return configError(std::string(key) + ": " + s.message());
  if (::access(dir.c_str(), W_OK) != 0) {
    return configError(std::string(key) + ": " + dir + " is not writable");
  }
  return core::Status::ok();
}

}  // namespace

core::Result<std::unique_ptr<core::OccupancyGrid>> loadPriorMap(const DaemonConfig& config) {
  auto p = hal::loadRosMap(config.map_file, config.max_map_cells);
  if (!p.isOk()) return configError("map_file: " + p.status().message());
  auto map = std::make_unique<core::OccupancyGrid>(p->geometry, config.mapping.grid);
  if (auto s = map->fromProbability(*p); !s.isOk()) return configError("map_file: " + s.message());
  return map;
}

core::Status checkConfig(const DaemonConfig& config) {
  if (auto s = config.validate(); !s.isOk()) return s;
  auto map = loadPriorMap(config);
  if (!map.isOk()) return map.status();
  const core::GridGeometry& g = (*map)->geometry();
  const core::CellIndex c = g.worldToCell(config.initial_pose.x_m, config.initial_pose.y_m);
  if (!g.contains(c)) {
    return configError("initial_pose (" + std::to_string(config.initial_pose.x_m) + ", " +
                       std::to_string(config.initial_pose.y_m) + ") lies outside the map (" +
                       core::describeGeometry(g) + ")");
  }
  if (config.mapping.tile_size_cells != 32) {
    return configError("mapping.tile_size_cells must be 32 (the wire's tile size)");
  }
  if (!config.persistence.snapshot_dir.empty()) {
    if (auto s = writableFolder(config.persistence.snapshot_dir, "persistence.snapshot_dir");
        !s.isOk()) {
      return s;
    }
  }
  if (!config.persistence.output_dir.empty()) {
    if (auto s = writableFolder(config.persistence.output_dir, "persistence.output_dir");
        !s.isOk()) {
      return s;
    }
  }
  return core::Status::ok();
}

core::Result<std::unique_ptr<Daemon>> Daemon::start(const DaemonConfig& config, int* exit_code) {
  std::unique_ptr<Daemon> d(new Daemon());
  int code = kExitRuntime;
  if (auto s = d->startUp(config, &code); !s.isOk()) {
    if (exit_code != nullptr) *exit_code = code;
    return s;
  }
  if (exit_code != nullptr) *exit_code = kExitOk;
  return d;
}

core::Status Daemon::startUp(const DaemonConfig& config, int* exit_code) {
  config_ = config;
  const int id = config.robot_id;
  *exit_code = kExitConfig;
  if (auto s = checkConfig(config); !s.isOk()) return s;
  auto prior = loadPriorMap(config);
  if (!prior.isOk()) return prior.status();
  prior_ = std::move(*prior);
  const core::GridGeometry geometry = prior_->geometry();
  *exit_code = kExitRuntime;

  // Resume from the newest valid snapshot of the same map.
  StartPose start;
  start.T_map_robot = config.initial_pose;
  std::vector<std::int16_t> snapshot_log_odds;
  std::vector<double> snapshot_times;
  if (!config.persistence.snapshot_dir.empty()) {
    auto store =
        SnapshotStore::open(config.persistence.snapshot_dir, config.persistence.keep_snapshots);
    if (!store.isOk()) return store.status();
    store_ = std::move(*store);
    if (store_->staleTemporariesRemoved() > 0) {
      logLine(id, "removed " + std::to_string(store_->staleTemporariesRemoved()) +
                      " unfinished snapshot temporaries (a previous run was killed)");
    }
    if (config.persistence.resume) {
      auto loaded = loadNewestSnapshot(*store_, config.max_map_cells, [&](const std::string& l) {
        ++report_.snapshots_skipped;
        logLine(id, l);
      });
      if (loaded.isOk() && !loaded->header.geometry.sameAs(geometry)) {
        logLine(id, "snapshot " + loaded->path + " is of another map (" +
                        core::describeGeometry(loaded->header.geometry) + " vs map_file " +
                        core::describeGeometry(geometry) + "): starting from map_file");
      } else if (loaded.isOk() && loaded->header.robot_id != id) {
        logLine(id, "snapshot " + loaded->path + " belongs to robot " +
                        std::to_string(loaded->header.robot_id) + ": starting from map_file");
      } else if (loaded.isOk()) {
        const auto n = static_cast<std::size_t>(geometry.cellCount());
        snapshot_log_odds.resize(n);
        snapshot_times.resize(n);
        decodeSnapshotCells(loaded->bytes.data(), loaded->header, config.mapping.grid.clamp_min,
                            config.mapping.grid.clamp_max, snapshot_log_odds.data(),
                            snapshot_times.data());
        prior_->mutableData() = snapshot_log_odds;
        report_.resumed = true;
        report_.snapshot_path = loaded->path;
        report_.snapshot_sequence = loaded->header.sequence;
        if (loaded->header.pose_valid) {
          start.from_odometry_frame = true;
          start.T_map_odom =
              loaded->header.T_map_robot.compose(loaded->header.T_odom_robot.inverse());
        }
        logLine(id,
                "resuming from snapshot " + loaded->path + " (sequence " +
                    std::to_string(loaded->header.sequence) + ", " +
                    (loaded->header.pose_valid ? "pose carried over by odometry"
                                               : "pose from initial_pose: it was not tracking") +
                    ")");
      } else {
        logLine(id, "no valid snapshot in " + config.persistence.snapshot_dir +
                        ": starting from map_file");
      }
    }
  }

  core::DeltaMapperOptions mapping = config.mapping;
  if (report_.resumed) mapping.time_map.initial_value = 0.0;  // the snapshot's values win
  auto mapper = core::DeltaMapper::create(mapping, *prior_);
  if (!mapper.isOk()) {
    *exit_code = kExitConfig;
    return configError("mapping: " + mapper.status().message());
  }
  mapper_ = std::move(*mapper);
  if (report_.resumed) {
    // The team merge onto an all-zero time-map takes every snapshot value (T' > 0 = T).
    core::PeerTile tile;
    tile.window = geometry.fullWindow();
    tile.log_odds = snapshot_log_odds.data();
    tile.time_values = snapshot_times.data();
    report_.time_map_restored = config.mapping.accept_peer_maps && mapper_->onPeerTile(tile).isOk();
    if (!report_.time_map_restored) {
      logLine(id, "time-map not restored (accept_peer_maps is off): it starts at 0");
    }
  }

  lcm_ = std::make_unique<::lcm::LCM>(config.lcm_url);
  if (!lcm_->good())
    return core::Status(core::StatusCode::kUnavailable, "cannot open LCM at " + config.lcm_url);
  MapExchangeOptions exchange_options = config.exchange;
  exchange_options.robot_id = id;
  auto exchange = MapExchange::create(exchange_options, *mapper_);
  if (!exchange.isOk()) {
    *exit_code = kExitConfig;
    return configError("exchange: " + exchange.status().message());
  }
  exchange_ = std::make_unique<MapExchangeEndpoint>(std::move(*exchange));
  std::vector<std::string> channels = exchange_->channels();
  for (const std::string& c : auctionChannels(config.motion, id)) channels.push_back(c);
  auto transport = LcmTransport::create(lcm_.get(), channels);
  if (!transport.isOk()) return transport.status();
  transport_ = std::move(*transport);

  logLine(
      id,
      std::string("opening devices: laser ") + hal::backendKindName(config.hal.laser) +
          (config.hal.laser == hal::BackendKind::kSerial ? " on " + config.hal.laser_port : "") +
          ", base " + hal::backendKindName(config.hal.base) +
          (config.hal.base == hal::BackendKind::kSerial ? " on " + config.hal.base_port : ""));
  auto devices = hal::openBackends(config.hal, lcm_.get());
  if (!devices.isOk()) return devices.status();
  devices_ = std::move(*devices);
  // No waiting for the world server's clock: until it ticks, the laser is silent (FAULT, base
  // stopped), and the loop recovers by itself once scans flow.
  worker_ = std::make_unique<DeltaMappingWorker>(mapper_->createJob());
  if (store_ != nullptr) {
    snapshots_ = std::make_unique<SnapshotWriter>(store_.get(), geometry, id);
  }
  SupervisorOptions so;
  log_prefix_ = "deltamapd[r" + std::to_string(id) + "]";
  so.log_prefix = log_prefix_.c_str();
  so.deadline_us = static_cast<std::int64_t>(config.loop.watchdog_deadline_ms) * 1000;
  supervisor_ = std::make_unique<Supervisor>(so, devices_->clock.get(), devices_->base.get(),
                                             &heartbeat_, &log_);
  RtLoopOptions lo;
  lo.robot_id = id;
  lo.loop = config.loop;
  lo.motion = config.motion;
  lo.snapshot_period_s = config.persistence.snapshot_period_s;
  lo.start = start;
  RtLoopParts parts;
  parts.laser = devices_->laser.get();
  parts.base = devices_->base.get();
  parts.clock = devices_->clock.get();
  parts.mapper = mapper_.get();
  parts.worker = worker_.get();
  parts.transport = transport_.get();
  parts.exchange = exchange_.get();
  parts.snapshots = snapshots_.get();
  parts.heartbeat = &heartbeat_;
  parts.log = &log_;
  parts.supervisor = supervisor_.get();
  auto loop = RtLoop::create(lo, parts);
  if (!loop.isOk()) return loop.status();
  loop_ = std::move(*loop);
  logLine(id, "running: map " + core::describeGeometry(geometry) + ", LCM " + config.lcm_url +
                  (store_ ? ", snapshots in " + config.persistence.snapshot_dir : "") +
                  (report_.resumed ? ", resumed" : ""));
  return core::Status::ok();
}

Daemon::~Daemon() {
  if (!shut_down_ && loop_ != nullptr) shutDown();
  // The LCM thread runs the HAL's handlers: stop it before the devices go.
  if (transport_) transport_->stop();
  loop_.reset();
  supervisor_.reset();
  worker_.reset();
  snapshots_.reset();
  devices_.reset();
  transport_.reset();
  exchange_.reset();
  lcm_.reset();
}

int Daemon::run(const std::atomic<bool>* stop) {
  supervisor_->start();
  supervisor_->notifyReady();
  loop_->run(stop);
  const core::Status s = shutDown();
  if (!s.isOk()) {
    logLine(config_.robot_id, "shutdown: " + s.message());
    return kExitRuntime;
  }
  return kExitOk;
}

core::Status Daemon::shutDown() {
  shut_down_ = true;
  const int id = config_.robot_id;
  supervisor_->notifyStopping();
  loop_->stopBase();
  loop_->finishPendingJob();
  core::Status result = core::Status::ok();
  const bool tracking = mapper_->estimate().state == core::TrackingState::kTracking;
  if (snapshots_ != nullptr) {
    const core::Status s =
        snapshots_->writeNow(*mapper_, devices_->clock->now(), loop_->scanOdometryPose(), tracking);
    if (s.isOk()) {
      logLine(id, "final snapshot written (sequence " +
                      std::to_string(snapshots_->stats().last_sequence) + ")");
    } else {
      result = s;
    }
  }
  if (!config_.persistence.output_dir.empty()) {
    const core::Status s =
        exportMaps(mapper_->map(), mapper_->timeMap(), config_.persistence.output_dir, id);
    if (s.isOk()) {
      logLine(id, "map and time-map written to " + config_.persistence.output_dir);
    } else if (result.isOk()) {
      result = s;
    }
  }
  supervisor_->stop();
  const RtLoopCounters& c = loop_->counters();
  logLine(id, "stopped: " + std::to_string(c.scans) + " scans, " +
                  std::to_string(mapper_->counters().merges_accepted) + " Δ-maps merged, " +
                  std::to_string(c.laser_faults) + " laser faults, " +
                  std::to_string(supervisor_->watchdogStops()) + " deadline stops");
  return result;
}

}  // namespace deltamap::daemon
