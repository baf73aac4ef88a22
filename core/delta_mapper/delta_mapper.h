#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/delta_mapper/dirty_tiles.h"
#include "core/delta_mapper/local_delta_mapping.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "core/matching/likelihood_field.h"
#include "core/matching/pose_tracker.h"
#include "core/merge/team_merge.h"
#include "core/scan/change_detector.h"
#include "core/scan/scan_store.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

struct DeltaMapperOptions {
  OccupancyGridOptions grid;
  TimeMapOptions time_map;
  ScanInsertionOptions time_map_insertion;  // rays that refresh the time-map
  LikelihoodFieldOptions likelihood;
  PoseTrackerOptions tracker;  // tracker.T_robot_laser is the laser mounting pose
  ChangeDetectorOptions change;
  ScanStoreOptions store;
  LocalDeltaMappingOptions local;
  int tile_size_cells = 32;
  // Roles (paper test 3): a robot that does not Δ-map still tracks and keeps its time-map.
  bool delta_mapping_enabled = true;
  bool accept_peer_maps = true;
  // Odometry older than this relative to a scan is too stale to predict from.
  double max_odometry_age_s = 0.5;
  // Beyond the paper: the last lead_in_scans tracked scans before Δ-awareness turns on are
  // kept and stored first when it does: the scans that built the evidence (a glimpse counts
  // only after several scans) belong to the episode. 0 disables.
  int lead_in_scans = 5;
  Status validate() const;
};

// What DeltaMapper is doing (paper Algorithm 1).
enum class DeltaMapperPhase {
  kTracking,    // map agrees with the laser
  kCollecting,  // Δ-awareness says "changing": (pose, scan) go into the store (lines 7-8)
  kJobReady,    // settled with a non-empty store: a local Δ-mapping job waits (line 10)
  kJobRunning,  // the job was taken by a worker; scans keep flowing
};
const char* deltaMapperPhaseName(DeltaMapperPhase phase);

// Health counters (never reset; reported by the daemon).
struct DeltaMapperCounters {
  std::uint64_t scans = 0;
  std::uint64_t scans_without_odometry = 0;
  std::uint64_t scans_rejected = 0;  // malformed (beam count, non-finite geometry)
  std::uint64_t odometry_rejected = 0;
  std::uint64_t stored_scans = 0;
  std::uint64_t jobs_started = 0;
  std::uint64_t merges_accepted = 0;
  std::uint64_t merges_refused = 0;
  std::uint64_t peer_tiles_merged = 0;
  std::uint64_t peer_tiles_rejected = 0;
  std::uint64_t lost_scans = 0;
};

// Per-scan outcome, for logging and the batch simulator.
struct ScanOutcome {
  bool processed = false;
  TrackingEstimate estimate;
  bool changing = false;
  double change_average = 0.0;
  bool stored = false;
  bool job_ready = false;
};

// What merging one peer tile did (DeltaMapper::onPeerTile), for the map exchange.
struct PeerTileOutcome {
  std::int64_t cells_taken = 0;    // cells whose log-odds or time value came from the peer
  std::int64_t state_changes = 0;  // cells whose tri-state changed (the tiles are marked dirty)
  // Cells where ours won the join and its tri-state differs from the peer's: the peer lacks
  // what the team merge would give it.
  std::int64_t kept_disagreeing = 0;
  // ... of them, cells where the time values tied (equal 8-bit values, or within
  // kTeamMergeTimeTie) and the larger log-odds decided.
  std::int64_t kept_disagreeing_tied = 0;
};

// The paper's Algorithm 1 as a pure state machine. Events in (onOdometry, onScan, onPeerTile),
// outputs out (map, time-map, dirty tiles to dispatch, pose). Nothing here reads a clock or a
// socket: time comes with the events, so every behaviour replays in a unit test.
//
// The expensive step (local Δ-mapping: scan graph alignment, Δ-map rendering, map alignment)
// never runs inside onScan. When the detector settles with a non-empty store, the phase becomes
// kJobReady; the owner calls takeJob() (O(stored scans) copy into a preallocated job, the store
// is free for the next episode at once), runs job->run() on any thread — it reads only the job,
// which holds its own copy of the map — and hands the result back with applyJob() on the loop
// thread. The batch simulator does all three inline; the daemon runs run() on a worker.
class DeltaMapper {
 public:
  // Reserves every buffer from the options and the map's geometry. Refuses invalid options.
  static Result<std::unique_ptr<DeltaMapper>> create(const DeltaMapperOptions& options,
                                                     const OccupancyGrid& initial_map);

  // Starts tracking at a known pose (the paper assumes position tracking).
  void initialize(const Pose2& T_map_robot, const Odometry& odometry);

  // Wheel odometry sample. Non-finite or out-of-order samples are rejected and counted.
  void onOdometry(const Odometry& odometry);
  // One laser scan: predict, correct, update the time-map, run Δ-awareness, store. No allocation.
  ScanOutcome onScan(const Scan& scan);
  // A peer's tile (paper §3.1 mergeMap): cell-wise, keep the peer's cell where T' > T. Cells
  // whose tri-state changed refresh the likelihood field and, with mark_dirty, mark their tiles
  // dirty (a new version, to forward); changes of time values or log-odds alone do not (two
  // robots would otherwise send each other the same tile forever). The window may be any size
  // inside the map. Allocates nothing. Does nothing when accept_peer_maps is off.
  Status onPeerTile(const PeerTile& tile, PeerTileOutcome* outcome = nullptr,
                    bool mark_dirty = true);

  DeltaMapperPhase phase() const { return phase_; }
  // Moves the stored episode and a snapshot of the map into `job` (allocated once by
  // createJob()). Requires phase() == kJobReady.
  Status takeJob(LocalDeltaMappingJob* job);
  // A job object sized for this mapper (call at start-up, once per worker).
  std::unique_ptr<LocalDeltaMappingJob> createJob() const;
  // Applies a finished job: an accepted Δ-map replaces the observed cells of the map, sets the
  // time-map to 1 there, refreshes the likelihood field and marks the tiles for dispatch.
  Status applyJob(const LocalDeltaMappingJob& job);

  const OccupancyGrid& map() const { return map_; }
  const TimeMap& timeMap() const { return time_map_; }
  const DirtyTiles& dirtyTiles() const { return dirty_tiles_; }
  DirtyTiles& mutableDirtyTiles() { return dirty_tiles_; }
  const TrackingEstimate& estimate() const { return tracker_.estimate(); }
  const ChangeDetector& changeDetector() const { return detector_; }
  const PoseTracker& tracker() const { return tracker_; }
  const ScanStore& store() const { return store_; }
  const DeltaMapperCounters& counters() const { return counters_; }
  const DeltaMapperOptions& options() const { return options_; }
  // Time-map step in seconds from the previous scan (for tests).
  TimestampUs lastScanStamp() const { return last_scan_stamp_us_; }

 private:
  DeltaMapper(const DeltaMapperOptions& options, const OccupancyGrid& initial_map);
  bool odometryAt(TimestampUs stamp_us, Pose2* T_odom_robot) const;
  void refreshAfterMapChange(const CellWindow& window);

  DeltaMapperOptions options_;
  OccupancyGrid map_;
  TimeMap time_map_;
  ScanInserter inserter_;
  LikelihoodField field_;
  PoseTracker tracker_;
  ChangeDetector detector_;
  ScanStore store_;
  DirtyTiles dirty_tiles_;
  DeltaMapperPhase phase_ = DeltaMapperPhase::kTracking;
  DeltaMapperCounters counters_;
  Odometry odom_prev_, odom_last_;
  int odom_count_ = 0;
  TimestampUs last_scan_stamp_us_ = 0;
  bool have_scan_ = false;
  bool initialized_ = false;
  // Ring of the last tracked scans while Δ-awareness was off (see lead_in_scans).
  std::vector<StoredScan> lead_in_;
  int lead_in_count_ = 0;
  int lead_in_next_ = 0;
  bool was_changing_ = false;
  // Stores the lead-in ring, oldest first, and empties it.
  void storeLeadIn();
  // Merges rows [y0, y1) of a peer tile (a contiguous part of its buffers) into the map.
  Status mergePeerRows(const PeerTile& tile, int y0, int y1, PeerTileOutcome* outcome,
                       CellWindow* changed);
  // Tri-state of the cells of a peer tile before its merge (reserved: one tile row block).
  std::vector<std::uint8_t> peer_state_before_;
};

}  // namespace deltamap::core
