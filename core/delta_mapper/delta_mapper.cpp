#include "core/delta_mapper/delta_mapper.h"

#include <algorithm>
#include <cmath>

namespace deltamap::core {

const char* deltaMapperPhaseName(DeltaMapperPhase phase) {
  switch (phase) {
    case DeltaMapperPhase::kTracking:
      return "tracking";
    case DeltaMapperPhase::kCollecting:
      return "collecting";
    case DeltaMapperPhase::kJobReady:
      return "job_ready";
    case DeltaMapperPhase::kJobRunning:
      return "job_running";
  }
  return "unknown";
}

Status DeltaMapperOptions::validate() const {
  if (auto s = grid.validate(); !s.isOk()) return s;
  if (auto s = time_map.validate(); !s.isOk()) return s;
  if (auto s = time_map_insertion.validate(); !s.isOk()) return s;
  if (auto s = likelihood.validate(); !s.isOk()) return s;
  if (auto s = tracker.validate(); !s.isOk()) return s;
  if (auto s = change.validate(); !s.isOk()) return s;
  if (auto s = store.validate(); !s.isOk()) return s;
  if (auto s = local.validate(); !s.isOk()) return s;
  if (tile_size_cells < 4 || tile_size_cells > 256) {
    return invalidArgument("delta_mapper.tile_size_cells must be in [4, 256]");
  }
  if (!std::isfinite(max_odometry_age_s) || max_odometry_age_s <= 0.0) {
    return invalidArgument("delta_mapper.max_odometry_age_s must be > 0");
  }
  if (lead_in_scans < 0 || lead_in_scans > 100) {
    return invalidArgument("delta_mapper.lead_in_scans must be in [0, 100]");
  }
  return Status::ok();
}

Result<std::unique_ptr<DeltaMapper>> DeltaMapper::create(const DeltaMapperOptions& options,
                                                         const OccupancyGrid& initial_map) {
  if (auto s = options.validate(); !s.isOk()) return s;
  std::unique_ptr<DeltaMapper> mapper(new DeltaMapper(options, initial_map));
  if (auto s = mapper->field_.rebuild(mapper->map_); !s.isOk()) return s;
  return mapper;
}

DeltaMapper::DeltaMapper(const DeltaMapperOptions& options, const OccupancyGrid& initial_map)
    : options_(options),
      map_(initial_map.geometry(), options.grid),
      time_map_(initial_map.geometry(), options.time_map),
      inserter_(initial_map.geometry(),
                [&] {
                  ScanInsertionOptions o = options.time_map_insertion;
                  o.update_occupancy = false;  // the map changes only through Δ-mapping and peers
                  return o;
                }()),
      field_(initial_map.geometry(), options.likelihood),
      tracker_(options.tracker),
      detector_(options.change, initial_map.geometry()),
      store_(options.store),
      dirty_tiles_(initial_map.geometry(), options.tile_size_cells),
      lead_in_(static_cast<std::size_t>(options.lead_in_scans)),
      peer_state_before_(static_cast<std::size_t>(std::max(
          options.tile_size_cells * options.tile_size_cells, initial_map.geometry().width()))) {
  map_.mutableData() = initial_map.data();
}

void DeltaMapper::initialize(const Pose2& T_map_robot, const Odometry& odometry) {
  tracker_.initialize(T_map_robot, odometry.pose);
  odom_prev_ = odom_last_ = odometry;
  odom_count_ = 1;
  initialized_ = true;
}

void DeltaMapper::onOdometry(const Odometry& odometry) {
  if (!odometry.pose.isFinite() || !std::isfinite(odometry.v_mps) ||
      !std::isfinite(odometry.w_radps) ||
      (odom_count_ > 0 && odometry.stamp_us < odom_last_.stamp_us)) {
    ++counters_.odometry_rejected;
    return;
  }
  odom_prev_ = odom_count_ > 0 ? odom_last_ : odometry;
  odom_last_ = odometry;
  ++odom_count_;
}

bool DeltaMapper::odometryAt(TimestampUs stamp_us, Pose2* T_odom_robot) const {
  if (odom_count_ == 0) return false;
  const double age_s = usToSeconds(stamp_us - odom_last_.stamp_us);
  if (std::abs(age_s) > options_.max_odometry_age_s) return false;
  const TimestampUs span = odom_last_.stamp_us - odom_prev_.stamp_us;
  if (span <= 0) {
    *T_odom_robot = odom_last_.pose;
    return true;
  }
  // Linear inter-/extrapolation on the relative motion between the last two samples.
  const double f = static_cast<double>(stamp_us - odom_prev_.stamp_us) / static_cast<double>(span);
  const Pose2 delta = odom_prev_.pose.between(odom_last_.pose);
  const Pose2 part{delta.x_m * f, delta.y_m * f, delta.theta_rad * f};
  *T_odom_robot = odom_prev_.pose.compose(part);
  return true;
}

ScanOutcome DeltaMapper::onScan(const Scan& scan) {
  ScanOutcome out;
  ++counters_.scans;
  if (scan.beam_count <= 0 || scan.beam_count > kMaxBeams || !std::isfinite(scan.angle_min_rad) ||
      !std::isfinite(scan.angle_increment_rad) || !std::isfinite(scan.range_max_m) ||
      scan.range_max_m <= 0.0) {
    ++counters_.scans_rejected;
    return out;
  }
  Pose2 T_odom_robot;
  if (!initialized_ || !odometryAt(scan.stamp_us, &T_odom_robot)) {
    ++counters_.scans_without_odometry;
    return out;
  }
  // Time-map step (eq. 3): only the local Δt between scans enters.
  if (have_scan_ && scan.stamp_us > last_scan_stamp_us_) {
    time_map_.step(usToSeconds(scan.stamp_us - last_scan_stamp_us_));
  }
  if (!have_scan_ || scan.stamp_us > last_scan_stamp_us_) last_scan_stamp_us_ = scan.stamp_us;
  have_scan_ = true;

  const TrackingEstimate& estimate = tracker_.onScan(&field_, scan, T_odom_robot, &map_);
  out.estimate = estimate;
  out.processed = true;
  const Pose2 T_map_laser = estimate.T_map_robot.compose(options_.tracker.T_robot_laser);
  inserter_.insert(T_map_laser, scan, &map_, &time_map_);
  inserter_.clearDirty();

  if (estimate.state != TrackingState::kTracking) {
    // The paper's Δ-awareness assumes a well-localised robot: a lost robot does not Δ-map.
    ++counters_.lost_scans;
    lead_in_count_ = 0;  // scans of a lost robot are no lead-in
    out.changing = detector_.changing();
    out.change_average = detector_.average();
    return out;
  }
  const bool changing = detector_.update(map_, T_map_laser, scan);
  out.changing = changing;
  out.change_average = detector_.average();
  if (!options_.delta_mapping_enabled) return out;

  const bool turned_on = changing && !was_changing_;
  was_changing_ = changing;
  if (!changing && !lead_in_.empty()) {
    StoredScan& e = lead_in_[static_cast<std::size_t>(lead_in_next_)];
    e.T_map_robot = estimate.T_map_robot;
    e.T_odom_robot = T_odom_robot;
    e.scan = scan;
    e.verdicts = detector_.beamVerdicts();
    lead_in_next_ = (lead_in_next_ + 1) % static_cast<int>(lead_in_.size());
    lead_in_count_ = std::min(lead_in_count_ + 1, static_cast<int>(lead_in_.size()));
  }
  if (changing) {
    if (phase_ == DeltaMapperPhase::kTracking) phase_ = DeltaMapperPhase::kCollecting;
    if (phase_ == DeltaMapperPhase::kCollecting || phase_ == DeltaMapperPhase::kJobRunning) {
      if (turned_on) storeLeadIn();
      // While a job runs, the (now empty) store already collects the next episode.
      if (store_.offer(estimate.T_map_robot, T_odom_robot, scan, &detector_.beamVerdicts())) {
        out.stored = true;
        ++counters_.stored_scans;
      }
    }
  } else if (phase_ == DeltaMapperPhase::kCollecting) {
    phase_ = store_.empty() ? DeltaMapperPhase::kTracking : DeltaMapperPhase::kJobReady;
  }
  out.job_ready = phase_ == DeltaMapperPhase::kJobReady;
  return out;
}

void DeltaMapper::storeLeadIn() {
  const int n = static_cast<int>(lead_in_.size());
  for (int k = 0; k < lead_in_count_; ++k) {
    const StoredScan& e =
        lead_in_[static_cast<std::size_t>((lead_in_next_ - lead_in_count_ + k + n) % n)];
    if (store_.offer(e.T_map_robot, e.T_odom_robot, e.scan, &e.verdicts)) ++counters_.stored_scans;
  }
  lead_in_count_ = 0;
}

std::unique_ptr<LocalDeltaMappingJob> DeltaMapper::createJob() const {
  LocalDeltaMappingOptions local = options_.local;
  // Merged cells are stamped by when the episode last saw them, on the time-map's clock.
  if (local.merge_recency) {
    local.renderer.recency_forgetting_time_s = options_.time_map.forgetting_time_s;
  }
  return std::make_unique<LocalDeltaMappingJob>(map_.geometry(), options_.grid, local,
                                                options_.store.capacity,
                                                options_.tracker.T_robot_laser);
}

Status DeltaMapper::takeJob(LocalDeltaMappingJob* job) {
  if (phase_ != DeltaMapperPhase::kJobReady) {
    return Status(StatusCode::kFailedPrecondition, "no local Δ-mapping job is ready");
  }
  if (auto s = job->load(store_, map_); !s.isOk()) return s;
  store_.clear();
  ++counters_.jobs_started;
  phase_ = DeltaMapperPhase::kJobRunning;
  return Status::ok();
}

Status DeltaMapper::applyJob(const LocalDeltaMappingJob& job) {
  if (phase_ != DeltaMapperPhase::kJobRunning) {
    return Status(StatusCode::kFailedPrecondition, "no local Δ-mapping job is running");
  }
  // Scans stored while the job ran form the next episode.
  phase_ = detector_.changing() ? DeltaMapperPhase::kCollecting
           : store_.empty()     ? DeltaMapperPhase::kTracking
                                : DeltaMapperPhase::kJobReady;
  if (!job.accepted()) {
    ++counters_.merges_refused;
    return Status::ok();
  }
  CellWindow changed;
  if (auto s = job.mergeInto(&map_, &time_map_, &changed, last_scan_stamp_us_); !s.isOk()) {
    ++counters_.merges_refused;
    return s;
  }
  ++counters_.merges_accepted;
  refreshAfterMapChange(changed);
  dirty_tiles_.markWindow(changed);
  return Status::ok();
}

Status DeltaMapper::onPeerTile(const PeerTile& tile, PeerTileOutcome* outcome, bool mark_dirty) {
  PeerTileOutcome local;
  PeerTileOutcome* out = outcome != nullptr ? outcome : &local;
  *out = PeerTileOutcome();
  if (!options_.accept_peer_maps) return Status::ok();
  const GridGeometry& g = map_.geometry();
  if (tile.window.empty() || tile.window.x0 < 0 || tile.window.y0 < 0 ||
      tile.window.x1 > g.width() || tile.window.y1 > g.height() || tile.log_odds == nullptr) {
    // teamMergeTile gives the detailed error.
    auto refused = teamMergeTile(tile, &map_, &time_map_);
    ++counters_.peer_tiles_rejected;
    return refused.isOk() ? invalidArgument("onPeerTile: bad tile") : refused.status();
  }
  // Rows are contiguous in the tile's buffers: merge in blocks that fit the reserved buffer.
  const int width = tile.window.width();
  const int rows_per_block =
      std::max(1, static_cast<int>(peer_state_before_.size()) / std::max(1, width));
  CellWindow changed{tile.window.x1, tile.window.y1, tile.window.x0, tile.window.y0};
  for (int y = tile.window.y0; y < tile.window.y1; y += rows_per_block) {
    const int y1 = std::min(tile.window.y1, y + rows_per_block);
    if (Status s = mergePeerRows(tile, y, y1, out, &changed); !s.isOk()) {
      ++counters_.peer_tiles_rejected;
      return s;
    }
  }
  ++counters_.peer_tiles_merged;
  if (out->state_changes > 0) {
    refreshAfterMapChange(changed);
    if (mark_dirty) dirty_tiles_.markWindow(changed);
  }
  return Status::ok();
}

Status DeltaMapper::mergePeerRows(const PeerTile& tile, int y0, int y1, PeerTileOutcome* out,
                                  CellWindow* changed) {
  const int map_width = map_.geometry().width();
  const CellWindow& w = tile.window;
  const int width = w.width();
  const std::int64_t offset = static_cast<std::int64_t>(y0 - w.y0) * width;
  PeerTile part = tile;
  part.window = {w.x0, y0, w.x1, y1};
  part.log_odds = tile.log_odds + offset;
  if (tile.time_values != nullptr) part.time_values = tile.time_values + offset;
  if (tile.time_quantized != nullptr) part.time_quantized = tile.time_quantized + offset;
  std::size_t k = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = w.x0; x < w.x1; ++x, ++k) {
      peer_state_before_[k] =
          static_cast<std::uint8_t>(map_.state(static_cast<std::int64_t>(y) * map_width + x));
    }
  }
  auto taken = teamMergeTile(part, &map_, &time_map_);
  if (!taken.isOk()) return taken.status();
  out->cells_taken += *taken;
  k = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = w.x0; x < w.x1; ++x, ++k) {
      const auto now = map_.state(static_cast<std::int64_t>(y) * map_width + x);
      if (static_cast<std::uint8_t>(now) != peer_state_before_[k]) {
        ++out->state_changes;
        changed->x0 = std::min(changed->x0, x);
        changed->y0 = std::min(changed->y0, y);
        changed->x1 = std::max(changed->x1, x + 1);
        changed->y1 = std::max(changed->y1, y + 1);
      } else if (now != map_.stateOf(part.log_odds[k])) {
        ++out->kept_disagreeing;
        const double own = time_map_.value(static_cast<std::int64_t>(y) * map_width + x);
        bool tied;
        if (part.time_quantized != nullptr) {
          const double clamped = std::fmin(1.0, std::fmax(0.0, own));
          tied = std::lround(clamped * 255.0) == part.time_quantized[k];
        } else {
          const double peer = part.time_values[k];
          tied = std::fabs(peer - own) <= kTeamMergeTimeTie * std::fmax(peer, own);
        }
        if (tied) ++out->kept_disagreeing_tied;
      }
    }
  }
  return Status::ok();
}

void DeltaMapper::refreshAfterMapChange(const CellWindow& window) {
  if (window.empty()) return;
  field_.update(map_, window);
}

}  // namespace deltamap::core
