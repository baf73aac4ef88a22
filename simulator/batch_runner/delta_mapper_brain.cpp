#include "simulator/batch_runner/delta_mapper_brain.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "daemon/exchange/exchange_config.h"
#include "simulator/batch_runner/coverage_link.h"

namespace deltamap::sim {

DeltaMapperBrain::DeltaMapperBrain(const BrainContext& context, const WanderOptions& wander,
                                   std::unique_ptr<core::DeltaMapper> mapper,
                                   std::unique_ptr<daemon::MapExchange> exchange)
    : context_(context),
      policy_(wander, context.seed),
      mapper_(std::move(mapper)),
      exchange_(std::move(exchange)) {
  job_ = mapper_->createJob();
}

core::Result<std::unique_ptr<RobotBrain>> DeltaMapperBrain::create(const BrainContext& context) {
  if (context.initial_map == nullptr) {
    return core::invalidArgument("delta_mapper brain needs the initial map");
  }
  YAML::Node extra;
  auto wander =
      parseWanderOptions(context.options, {"forgetting_time_s", "exchange", "coverage"}, &extra);
  if (!wander) return core::invalidArgument("delta_mapper " + wander.status().message());
  core::DeltaMapperOptions o;
  o.time_map = context.time_map;
  try {
    if (extra["forgetting_time_s"]) {
      o.time_map.forgetting_time_s = extra["forgetting_time_s"].as<double>();
    }
  } catch (const YAML::Exception& e) {
    return core::invalidArgument(std::string("delta_mapper brain_options: ") + e.what());
  }
  o.tracker.T_robot_laser = context.T_robot_laser;
  o.delta_mapping_enabled = context.role.delta_mapping;
  o.accept_peer_maps = context.role.receive_maps;
  core::Status v = o.validate();
  if (!v) return core::invalidArgument("delta_mapper options: " + v.message());
  core::OccupancyGrid initial(context.initial_map->geometry, o.grid);
  core::Status s = initial.fromTriState(*context.initial_map);
  if (!s) return s;
  auto mapper = core::DeltaMapper::create(o, initial);
  if (!mapper) return mapper.status();
  daemon::MapExchangeOptions xo;
  xo.robot_id = context.robot_index;
  if (extra["exchange"]) {
    core::Status xs = daemon::readMapExchangeOptions(extra["exchange"], "brain_options", &xo);
    if (!xs) return xs;
  }
  auto exchange = daemon::MapExchange::create(xo, **mapper);
  if (!exchange)
    return core::invalidArgument("delta_mapper exchange: " + exchange.status().message());
  std::unique_ptr<DeltaMapperBrain> brain(
      new DeltaMapperBrain(context, *wander, std::move(*mapper), std::move(*exchange)));
  if (extra["coverage"]) {
    auto coverage = parseCoverageOptions(extra["coverage"], context);
    if (!coverage) return core::invalidArgument("delta_mapper " + coverage.status().message());
    auto link = CoverageLink::create(context, *coverage, initial.geometry());
    if (!link) return link.status();
    brain->coverage_ = std::move(*link);
  }
  return std::unique_ptr<RobotBrain>(std::move(brain));
}

DeltaMapperBrain::~DeltaMapperBrain() = default;

void DeltaMapperBrain::velocityCommand(double* v_mps, double* w_radps) {
  if (coverage_ != nullptr && coverage_->enabled()) {
    coverage_->command(v_mps, w_radps);  // coverage, or the wander through its safety filter
  } else {
    policy_.command(v_mps, w_radps);
  }
}

void DeltaMapperBrain::onStall() {
  policy_.onStall();
  if (coverage_ != nullptr) coverage_->onStall();
}

std::vector<std::pair<std::string, std::string>> DeltaMapperBrain::extraOutputs() const {
  if (coverage_ == nullptr) return {};
  return {{"coverage_" + context_.robot_name + ".yaml", coverage_->summaryYaml()}};
}

void DeltaMapperBrain::onOdometry(const core::Odometry& odometry) {
  last_odometry_ = odometry;
  if (!initialized_) {
    // Robots start localized (paper §5): the map frame is the world frame.
    mapper_->initialize(context_.T_world_odom.compose(odometry.pose), odometry);
    initialized_ = true;
    return;
  }
  mapper_->onOdometry(odometry);
}

void DeltaMapperBrain::onScan(const core::Scan& scan, const core::Odometry& odometry) {
  if (!initialized_) onOdometry(odometry);
  if (context_.truth_pose != nullptr) {
    if (truth_ring_.empty()) truth_ring_.resize(4096);
    truth_ring_[truth_next_] = {scan.stamp_us, *context_.truth_pose};
    truth_next_ = (truth_next_ + 1) % truth_ring_.size();
  }
  mapper_->onScan(scan);
  last_scan_us_ = scan.stamp_us;
  policy_.onScan(scan);
  if (coverage_ != nullptr) {
    double v = 0.0, w = 0.0;
    policy_.command(&v, &w);
    coverage_->onScan(mapper_->map(), mapper_->timeMap(), estimatedPose(),
                      mapper_->estimate().state == core::TrackingState::kTracking, scan, v, w);
  }
  const std::uint64_t merged_before = mapper_->counters().merges_accepted;
  if (mapper_->phase() == core::DeltaMapperPhase::kJobReady) runJobAndAudit(scan);
  // The loop's exchange duties (Algorithm 1, line 14: dispatch after an accepted Δ-map).
  if (mapper_->counters().merges_accepted > merged_before) {
    exchange_->afterMapChange(mapper_.get(), now());
  }
  exchange_->poll(mapper_.get(), now());
  publishOutbox();
}

core::TimestampUs DeltaMapperBrain::now() const {
  return context_.clock != nullptr ? context_.clock->now() : last_scan_us_;
}

void DeltaMapperBrain::publishOutbox() {
  exchange_->drain([&](const daemon::OutgoingMessage& m) {
    const bool map_message = m.channel != daemon::ExchangeChannel::kTileRequest;
    if ((map_message && !context_.role.send_maps) || context_.peers == nullptr) {
      ++stats_.messages_withheld;
      return;
    }
    context_.peers->publish(m.channel_name, m.data, m.size);
    ++stats_.messages_published;
  });
}

bool DeltaMapperBrain::truthAt(core::TimestampUs stamp_us, core::Pose2* pose) const {
  for (const TruthSample& t : truth_ring_) {
    if (t.stamp_us == stamp_us) {
      *pose = t.pose;
      return true;
    }
  }
  return false;
}

void DeltaMapperBrain::runJobAndAudit(const core::Scan& scan) {
  // The batch simulator runs the local Δ-mapping inline (the daemon uses a worker).
  if (!mapper_->takeJob(job_.get()).isOk()) return;
  job_->run();
  const bool audit = context_.truth != nullptr && job_->accepted();
  if (audit) mapper_->map().toTriState(&before_);
  const std::uint64_t accepted_before = mapper_->counters().merges_accepted;
  mapper_->applyJob(*job_);
  ++stats_.jobs_run;
  if (audit_.empty()) {
    audit_ =
        "t_s,scans,accepted,dx_m,dy_m,dtheta_rad,acceptance,unsupported,suppressed,flipped,"
        "now_right,now_wrong,occ_to_free_wrong,free_to_occ_wrong,tracked_err_max_m,"
        "aligned_err_max_m,tracked_err_max_rad,aligned_err_max_rad,wrong_x0_m,wrong_y0_m,"
        "wrong_x1_m,wrong_y1_m,changed_structure_fraction,reason\n";
  }
  // Worst ground-truth error of the tracked and of the aligned poses of the episode.
  double tracked_m = -1.0, aligned_m = -1.0, tracked_rad = -1.0, aligned_rad = -1.0;
  for (int i = 0; i < job_->scanCount(); ++i) {
    core::Pose2 truth;
    if (!truthAt(job_->scan(i).stamp_us, &truth)) continue;
    const core::Pose2 et = truth.between(job_->trackedPoses()[static_cast<std::size_t>(i)]);
    tracked_m = std::max(tracked_m, std::hypot(et.x_m, et.y_m));
    tracked_rad = std::max(tracked_rad, std::abs(et.theta_rad));
    if (static_cast<std::size_t>(i) < job_->alignedPoses().size()) {
      const core::Pose2 ea = truth.between(job_->alignedPoses()[static_cast<std::size_t>(i)]);
      aligned_m = std::max(aligned_m, std::hypot(ea.x_m, ea.y_m));
      aligned_rad = std::max(aligned_rad, std::abs(ea.theta_rad));
    }
  }
  std::int64_t flipped = 0, right = 0, wrong = 0, eroded = 0, phantom = 0;
  double wx0 = 0.0, wy0 = 0.0, wx1 = 0.0, wy1 = 0.0;  // bounding box of the wrong cells
  const bool merged = mapper_->counters().merges_accepted > accepted_before;
  if (audit && merged) {
    const core::OccupancyGrid& map = mapper_->map();
    const auto kOcc = static_cast<std::uint8_t>(core::CellState::kOccupied);
    const auto kFree = static_cast<std::uint8_t>(core::CellState::kFree);
    for (std::int64_t i = 0; i < map.geometry().cellCount(); ++i) {
      const auto now = static_cast<std::uint8_t>(map.state(i));
      const std::uint8_t was = before_.cells[static_cast<std::size_t>(i)];
      if (now == was) continue;
      ++flipped;
      const std::uint8_t truth = context_.truth->cells[static_cast<std::size_t>(i)];
      if (now == truth) {
        ++right;
      } else {
        double x, y;
        map.geometry().cellCenter(map.geometry().fromLinear(i), &x, &y);
        if (wrong == 0) {
          wx0 = wx1 = x;
          wy0 = wy1 = y;
        }
        wx0 = std::min(wx0, x);
        wy0 = std::min(wy0, y);
        wx1 = std::max(wx1, x);
        wy1 = std::max(wy1, y);
        ++wrong;
        if (was == kOcc && now == kFree) ++eroded;
        if (was == kFree && now == kOcc) ++phantom;
      }
    }
  }
  const core::AlignmentResult& a = job_->alignment();
  std::string reason = job_->reason();
  for (char& c : reason) {
    if (c == ',' || c == '\n') c = ';';
  }
  char line[256];
  std::snprintf(line, sizeof(line),
                "%.2f,%d,%d,%.4f,%.4f,%.5f,%.4f,%lld,%lld,%lld,%lld,%lld,%lld,%lld,",
                core::usToSeconds(scan.stamp_us), job_->scanCount(), merged ? 1 : 0, a.x_m, a.y_m,
                a.theta_rad, a.acceptance, static_cast<long long>(job_->unsupportedCells()),
                static_cast<long long>(job_->suppressedCells()), static_cast<long long>(flipped),
                static_cast<long long>(right), static_cast<long long>(wrong),
                static_cast<long long>(eroded), static_cast<long long>(phantom));
  audit_ += line;
  std::snprintf(line, sizeof(line), "%.4f,%.4f,%.5f,%.5f,%.2f,%.2f,%.2f,%.2f,%.3f,", tracked_m,
                aligned_m, tracked_rad, aligned_rad, wx0, wy0, wx1, wy1,
                job_->changedStructureFraction());
  audit_ += line;
  audit_ += reason;
  audit_ += '\n';
}

void DeltaMapperBrain::onTeamMessage(int from, const char* channel, const std::uint8_t* data,
                                     std::size_t size) {
  if (coverage_ != nullptr && coverage_->onPeerMessage(from, data, size)) return;
  exchange_->onMessage(channel, data, size, now(), mapper_.get());
}

core::Pose2 DeltaMapperBrain::estimatedPose() const {
  if (!initialized_) return context_.T_world_odom;
  return mapper_->estimate().T_map_robot;
}

}  // namespace deltamap::sim
