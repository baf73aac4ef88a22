#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "simulator/batch_runner/robot_brain.h"
#include "simulator/batch_runner/wander_brain.h"

namespace deltamap::sim {

class CoverageLink;

// Counters of the Δ-mapping brain (beyond DeltaMapper's own).
struct DeltaMapperBrainStats {
  std::uint64_t jobs_run = 0;
  std::uint64_t tiles_sent = 0;
  std::uint64_t tiles_received = 0;
  std::uint64_t tiles_malformed = 0;
};

// Encodes one map tile (window, log-odds, quantized time-map) as an opaque message for the
// simulated network: "DT", version 1, pad, int32 x0 y0 x1 y1, int16 log-odds, uint8 times
// (little-endian). out is resized to fit (capacity reserved by the caller).
void encodeMapTile(const core::CellWindow& window, const core::OccupancyGrid& map,
                   const core::TimeMap& time_map, std::vector<std::uint8_t>* out);

// Decodes a tile message, checking every length and the window against the geometry before
// touching memory. log_odds / times must hold max_cells entries.
core::Status decodeMapTile(const std::uint8_t* data, std::size_t size,
                           const core::GridGeometry& geometry, int max_cells,
                           core::CellWindow* window, std::int16_t* log_odds, std::uint8_t* times);

// The paper's pipeline as a brain: core::DeltaMapper (pose tracking, time-map, Δ-awareness,
// local Δ-mapping run inline when a job is ready, team merge of received tiles), the wander
// policy for motion (coverage lands later), map tiles sent after each accepted Δ-map when the
// role says so. Roles (paper test 3) map onto delta_mapping_enabled / accept_peer_maps.
class DeltaMapperBrain final : public RobotBrain {
 public:
  static core::Result<std::unique_ptr<RobotBrain>> create(const BrainContext& context);
  ~DeltaMapperBrain() override;

  void onScan(const core::Scan& scan, const core::Odometry& odometry) override;
  void onOdometry(const core::Odometry& odometry) override;
  void onPeerMessage(int from, const std::uint8_t* data, std::size_t size) override;
  core::Pose2 estimatedPose() const override;
  // With brain_options.coverage: the coverage motion's command, or the wander's through the
  // follower's safety filter; else the wander's.
  void velocityCommand(double* v_mps, double* w_radps) override;
  const core::OccupancyGrid* map() const override { return &mapper_->map(); }
  const core::TimeMap* timeMap() const override { return &mapper_->timeMap(); }
  void onStall() override;
  std::vector<std::pair<std::string, std::string>> extraOutputs() const override;
  const DeltaMapperBrainStats& stats() const { return stats_; }
  // One row per local Δ-mapping job; with the simulator's ground truth, what an accepted merge
  // changed in the map, split into cells now right and cells now wrong.
  std::string auditCsv() const override { return audit_; }

 private:
  DeltaMapperBrain(const BrainContext& context, const WanderOptions& wander,
                   std::unique_ptr<core::DeltaMapper> mapper);
  void dispatchDirtyTiles();
  void runJobAndAudit(const core::Scan& scan);

  BrainContext context_;
  WanderPolicy policy_;
  std::unique_ptr<core::DeltaMapper> mapper_;
  std::unique_ptr<CoverageLink> coverage_;  // null unless brain_options.coverage is given
  std::unique_ptr<core::LocalDeltaMappingJob> job_;
  bool initialized_ = false;
  core::Odometry last_odometry_;
  std::vector<int> dirty_;
  std::vector<std::uint8_t> message_;
  std::vector<std::int16_t> rx_log_odds_;
  std::vector<std::uint8_t> rx_times_;
  DeltaMapperBrainStats stats_;
  std::string audit_;
  core::TriStateGrid before_;  // the map before a merge (audit only)
  // Ground-truth robot poses of the latest scans by stamp (audit only), a ring.
  struct TruthSample {
    core::TimestampUs stamp_us = -1;
    core::Pose2 pose;
  };
  std::vector<TruthSample> truth_ring_;
  std::size_t truth_next_ = 0;
  bool truthAt(core::TimestampUs stamp_us, core::Pose2* pose) const;
};

}  // namespace deltamap::sim
