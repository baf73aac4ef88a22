#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "daemon/exchange/map_exchange.h"
#include "simulator/batch_runner/robot_brain.h"
#include "simulator/batch_runner/wander_brain.h"

namespace deltamap::sim {

class CoverageLink;

// Counters of the Δ-mapping brain (beyond DeltaMapper's and the exchange's own).
struct DeltaMapperBrainStats {
  std::uint64_t jobs_run = 0;
  std::uint64_t messages_published = 0;  // exchange messages handed to the network
  std::uint64_t messages_withheld = 0;   // tiles / digests not sent: the role sends no maps
};

// The paper's pipeline as a brain: core::DeltaMapper (pose tracking, time-map, Δ-awareness,
// local Δ-mapping run inline when a job is ready, team merge of received tiles), the wander
// policy for motion (coverage lands later), and the robots' own map exchange
// (daemon::MapExchange: the same engine and the same LCM messages as deltamapd, over the
// simulated network). Roles (paper test 3): delta_mapping -> delta_mapping_enabled,
// receive_maps -> accept_peer_maps, send_maps false -> no tiles or digests leave the robot.
// brain_options may hold an "exchange:" section (daemon/exchange/exchange_config.h).
class DeltaMapperBrain final : public RobotBrain {
 public:
  static core::Result<std::unique_ptr<RobotBrain>> create(const BrainContext& context);
  ~DeltaMapperBrain() override;

  void onScan(const core::Scan& scan, const core::Odometry& odometry) override;
  void onOdometry(const core::Odometry& odometry) override;
  void onTeamMessage(int from, const char* channel, const std::uint8_t* data,
                     std::size_t size) override;
  const daemon::ExchangeCounters* exchangeCounters() const override {
    return &exchange_->counters();
  }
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
                   std::unique_ptr<core::DeltaMapper> mapper,
                   std::unique_ptr<daemon::MapExchange> exchange);
  // Moves the exchange's outbox onto the network (withholding maps when the role sends none).
  void publishOutbox();
  core::TimestampUs now() const;
  void runJobAndAudit(const core::Scan& scan);

  BrainContext context_;
  WanderPolicy policy_;
  std::unique_ptr<core::DeltaMapper> mapper_;
  std::unique_ptr<core::LocalDeltaMappingJob> job_;
  std::unique_ptr<daemon::MapExchange> exchange_;
  std::unique_ptr<CoverageLink> coverage_;  // null unless brain_options.coverage is given
  bool initialized_ = false;
  core::Odometry last_odometry_;
  core::TimestampUs last_scan_us_ = 0;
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
