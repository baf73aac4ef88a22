#include "simulator/batch_runner/delta_mapper_brain.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "simulator/batch_runner/coverage_link.h"

namespace deltamap::sim {
namespace {

constexpr std::size_t kTileHeaderBytes = 20;

void putI32(std::uint8_t* p, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  p[0] = static_cast<std::uint8_t>(u);
  p[1] = static_cast<std::uint8_t>(u >> 8);
  p[2] = static_cast<std::uint8_t>(u >> 16);
  p[3] = static_cast<std::uint8_t>(u >> 24);
}

std::int32_t getI32(const std::uint8_t* p) {
  return static_cast<std::int32_t>(
      static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
      (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24));
}

}  // namespace

void encodeMapTile(const core::CellWindow& w, const core::OccupancyGrid& map,
                   const core::TimeMap& time_map, std::vector<std::uint8_t>* out) {
  const std::size_t n = static_cast<std::size_t>(w.width()) * static_cast<std::size_t>(w.height());
  out->resize(kTileHeaderBytes + 3 * n);
  std::uint8_t* p = out->data();
  p[0] = 'D';
  p[1] = 'T';
  p[2] = 1;
  p[3] = 0;
  putI32(p + 4, w.x0);
  putI32(p + 8, w.y0);
  putI32(p + 12, w.x1);
  putI32(p + 16, w.y1);
  std::uint8_t* cells = p + kTileHeaderBytes;
  const core::GridGeometry& g = map.geometry();
  std::size_t k = 0;
  for (int y = w.y0; y < w.y1; ++y) {
    for (int x = w.x0; x < w.x1; ++x, ++k) {
      const auto v = static_cast<std::uint16_t>(map.logOdds(g.linear({x, y})));
      cells[2 * k] = static_cast<std::uint8_t>(v);
      cells[2 * k + 1] = static_cast<std::uint8_t>(v >> 8);
    }
  }
  time_map.exportQuantized(w, cells + 2 * n);
}

core::Status decodeMapTile(const std::uint8_t* data, std::size_t size,
                           const core::GridGeometry& geometry, int max_cells,
                           core::CellWindow* window, std::int16_t* log_odds, std::uint8_t* times) {
  if (data == nullptr || size < kTileHeaderBytes) return core::dataLoss("tile: truncated header");
  if (data[0] != 'D' || data[1] != 'T' || data[2] != 1) {
    return core::invalidArgument("tile: bad magic or version");
  }
  core::CellWindow w{getI32(data + 4), getI32(data + 8), getI32(data + 12), getI32(data + 16)};
  if (w.empty() || w.x0 < 0 || w.y0 < 0 || w.x1 > geometry.width() || w.y1 > geometry.height()) {
    return core::invalidArgument("tile: window outside the map");
  }
  const std::int64_t n = static_cast<std::int64_t>(w.width()) * w.height();
  if (n > max_cells) return core::outOfRange("tile: more cells than a tile holds");
  if (size != kTileHeaderBytes + 3 * static_cast<std::size_t>(n)) {
    return core::dataLoss("tile: length does not match its window");
  }
  const std::uint8_t* cells = data + kTileHeaderBytes;
  for (std::int64_t k = 0; k < n; ++k) {
    log_odds[k] = static_cast<std::int16_t>(static_cast<std::uint16_t>(cells[2 * k]) |
                                            (static_cast<std::uint16_t>(cells[2 * k + 1]) << 8));
  }
  std::memcpy(times, cells + 2 * n, static_cast<std::size_t>(n));
  *window = w;
  return core::Status::ok();
}

DeltaMapperBrain::DeltaMapperBrain(const BrainContext& context, const WanderOptions& wander,
                                   std::unique_ptr<core::DeltaMapper> mapper)
    : context_(context), policy_(wander, context.seed), mapper_(std::move(mapper)) {
  job_ = mapper_->createJob();
  const int tiles = mapper_->dirtyTiles().tileCount();
  dirty_.resize(static_cast<std::size_t>(tiles));
  const int ts = mapper_->dirtyTiles().tileSize();
  message_.reserve(kTileHeaderBytes + 3 * static_cast<std::size_t>(ts * ts));
  rx_log_odds_.resize(static_cast<std::size_t>(ts * ts));
  rx_times_.resize(static_cast<std::size_t>(ts * ts));
}

core::Result<std::unique_ptr<RobotBrain>> DeltaMapperBrain::create(const BrainContext& context) {
  if (context.initial_map == nullptr) {
    return core::invalidArgument("delta_mapper brain needs the initial map");
  }
  YAML::Node extra;
  auto wander = parseWanderOptions(context.options, {"forgetting_time_s", "coverage"}, &extra);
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
  std::unique_ptr<DeltaMapperBrain> brain(
      new DeltaMapperBrain(context, *wander, std::move(*mapper)));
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
  policy_.onScan(scan);
  if (coverage_ != nullptr) {
    double v = 0.0, w = 0.0;
    policy_.command(&v, &w);
    coverage_->onScan(mapper_->map(), mapper_->timeMap(), estimatedPose(),
                      mapper_->estimate().state == core::TrackingState::kTracking, scan, v, w);
  }
  if (mapper_->phase() == core::DeltaMapperPhase::kJobReady) runJobAndAudit(scan);
  dispatchDirtyTiles();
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

void DeltaMapperBrain::dispatchDirtyTiles() {
  core::DirtyTiles& tiles = mapper_->mutableDirtyTiles();
  if (tiles.dirtyCount() == 0) return;
  if (context_.role.send_maps && context_.peers != nullptr) {
    const int n = tiles.collectDirty(dirty_.data(), static_cast<int>(dirty_.size()));
    for (int i = 0; i < n; ++i) {
      encodeMapTile(tiles.tileWindow(dirty_[i]), mapper_->map(), mapper_->timeMap(), &message_);
      context_.peers->broadcast(message_.data(), message_.size());
      ++stats_.tiles_sent;
    }
  }
  tiles.clearDirty();
}

void DeltaMapperBrain::onPeerMessage(int from, const std::uint8_t* data, std::size_t size) {
  if (coverage_ != nullptr && coverage_->onPeerMessage(from, data, size)) return;
  core::PeerTile tile;
  const core::Status s =
      decodeMapTile(data, size, mapper_->map().geometry(), static_cast<int>(rx_times_.size()),
                    &tile.window, rx_log_odds_.data(), rx_times_.data());
  if (!s) {
    ++stats_.tiles_malformed;
    return;
  }
  tile.log_odds = rx_log_odds_.data();
  tile.time_quantized = rx_times_.data();
  if (mapper_->onPeerTile(tile).isOk()) ++stats_.tiles_received;
}

core::Pose2 DeltaMapperBrain::estimatedPose() const {
  if (!initialized_) return context_.T_world_odom;
  return mapper_->estimate().T_map_robot;
}

}  // namespace deltamap::sim
