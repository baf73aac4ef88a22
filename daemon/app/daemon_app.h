#pragma once

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <memory>
#include <string>

#include "core/delta_mapper/delta_mapper.h"
#include "core/grid/occupancy_grid.h"
#include "core/types/status.h"
#include "daemon/config/daemon_config.h"
#include "daemon/health/log_ring.h"
#include "daemon/health/supervisor.h"
#include "daemon/persistence/snapshot_store.h"
#include "daemon/persistence/snapshot_writer.h"
#include "daemon/rt_loop/delta_mapping_worker.h"
#include "daemon/rt_loop/map_exchange_endpoint.h"
#include "daemon/rt_loop/rt_loop.h"
#include "daemon/transport/lcm_transport.h"
#include "hal/backends/backends.h"

namespace deltamap::daemon {

// Exit codes of deltamapd (also in --help).
constexpr int kExitOk = 0;
constexpr int kExitRuntime = 1;  // a device or LCM would not open, a shutdown write failed
constexpr int kExitConfig = 2;   // bad configuration: unknown key, wrong type, out of range,
                                 // unreadable map, a start pose outside the map

// The prior map of a configuration, as the mapper's grid. kInvalidArgument (a configuration
// error) naming the file when it cannot be read or is larger than max_map_cells.
core::Result<std::unique_ptr<core::OccupancyGrid>> loadPriorMap(const DaemonConfig& config);

// Checks a configuration without opening any device: the values (validate()), the map file
// loads, the start pose lies inside the map, the snapshot and output folders can be created.
core::Status checkConfig(const DaemonConfig& config);

// What start-up did, for the log and for tests.
struct StartReport {
  bool resumed = false;       // map, time-map and pose came from a snapshot
  std::string snapshot_path;  // the snapshot used
  std::int64_t snapshot_sequence = -1;
  int snapshots_skipped = 0;       // newer snapshots that did not verify
  bool time_map_restored = false;  // false when resuming with accept_peer_maps off
};

// deltamapd assembled: prior map (or the newest valid snapshot), DeltaMapper, LCM with its
// transport thread, the map exchange, the HAL devices, the Δ-mapping worker, the snapshot
// writer, the supervisor and the real-time loop, which run() drives on the calling thread.
// Start-up reserves everything; shutdown (run() returning) stops the base, finishes a running
// job, writes a final snapshot and the exports, and closes devices after the LCM thread.
class Daemon {
 public:
  // One-line error on failure; *exit_code says whether it was the configuration (2) or the
  // environment (1).
  static core::Result<std::unique_ptr<Daemon>> start(const DaemonConfig& config, int* exit_code);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Runs the loop until *stop turns true, then shuts down; returns the exit code.
  int run(const std::atomic<bool>* stop);

  const StartReport& startReport() const { return report_; }
  ::lcm::LCM* lcm() { return lcm_.get(); }
  const RtLoop& loop() const { return *loop_; }
  const core::DeltaMapper& mapper() const { return *mapper_; }
  const Supervisor& supervisor() const { return *supervisor_; }

 private:
  Daemon() = default;
  core::Status startUp(const DaemonConfig& config, int* exit_code);
  core::Status shutDown();

  DaemonConfig config_;
  StartReport report_;
  std::unique_ptr<core::OccupancyGrid> prior_;
  std::unique_ptr<core::DeltaMapper> mapper_;
  std::unique_ptr<::lcm::LCM> lcm_;
  std::unique_ptr<MapExchangeEndpoint> exchange_;
  std::unique_ptr<LcmTransport> transport_;
  std::unique_ptr<hal::HalBackends> devices_;
  std::unique_ptr<DeltaMappingWorker> worker_;
  std::unique_ptr<SnapshotStore> store_;
  std::unique_ptr<SnapshotWriter> snapshots_;
  LoopHeartbeat heartbeat_;
  LogRing log_;
  std::unique_ptr<Supervisor> supervisor_;
  std::unique_ptr<RtLoop> loop_;
  bool shut_down_ = false;
  std::string log_prefix_;  // "deltamapd[r<id>]"
};

}  // namespace deltamap::daemon
