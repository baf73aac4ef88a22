#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/coverage/coverage_motion.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "hal/lcm/auction_codec.h"
#include "simulator/batch_runner/robot_brain.h"

namespace deltamap::sim {

// The scenario's coverage keys (brain_options.coverage of a delta_mapper robot).
struct CoverageBrainOptions {
  bool enabled = false;
  // Seconds after the robot's first scan when it switches from the wander to coverage (paper
  // §5: the rovers start with obstacle avoidance and cover once Δ-mapping starts; the paper's
  // scenarios start the fork-lift at 60 s).
  double start_s = 60.0;
  core::CoverageMotionOptions motion;
};

// Reads brain_options.coverage (a mapping; unknown keys are errors). The auction's rotation is
// the team in robot order (ids 0..n-1); the footprint is robot_radius_m (default: the simulated
// P3-DX's 0.25 m).
core::Result<CoverageBrainOptions> parseCoverageOptions(const YAML::Node& node,
                                                        const BrainContext& context);

// A core::CoverageMotion inside a simulator brain. The auction's messages travel over the
// simulated network as the LCM types of lcmtypes/deltamap (auction_call_t, bid_t, award_t,
// award_ack_t, goal_t) encoded with header_t (schema, sender, per-type seq, local stamp), and are
// decoded on receipt with hal::checkedDecode, as the daemon will; bids and acks go to the
// auctioneer only, the rest to the team. Buffers are reserved at creation; steady state
// allocates nothing outside planning.
class CoverageLink {
 public:
  static core::Result<std::unique_ptr<CoverageLink>> create(const BrainContext& context,
                                                            const CoverageBrainOptions& options,
                                                            const core::GridGeometry& geometry);
  ~CoverageLink();

  // One scan: drives the motion and the auction. fallback_v/w: what the wander wants now. The
  // command (command()) is the coverage motion's, or the wander's passed through the path
  // follower's safety filter (also before coverage starts). True when coverage drives.
  bool onScan(const core::OccupancyGrid& map, const core::TimeMap& time_map,
              const core::Pose2& T_map_robot, bool pose_trusted, const core::Scan& scan,
              double fallback_v_mps, double fallback_w_radps);
  void command(double* v_mps, double* w_radps) const {
    *v_mps = v_;
    *w_radps = w_;
  }
  bool driving() const { return driving_; }
  // False when coverage is off (enabled: false): the brain's wander drives unfiltered.
  bool enabled() const { return options_.enabled; }
  void onStall();
  // True when the bytes are an auction message (then consumed here, valid or not).
  bool onPeerMessage(int from, const std::uint8_t* data, std::size_t size);

  const core::CoverageMotion& motion() const { return *motion_; }
  // Per-robot figures as YAML (coverage_<robot>.yaml).
  std::string summaryYaml() const;
  std::uint64_t malformed() const { return malformed_; }

 private:
  CoverageLink(const BrainContext& context, const CoverageBrainOptions& options,
               std::unique_ptr<core::CoverageMotion> motion);
  void flush(core::TimestampUs now_us);

  BrainContext context_;
  CoverageBrainOptions options_;
  std::unique_ptr<core::CoverageMotion> motion_;
  bool started_ = false;
  core::TimestampUs first_scan_us_ = -1;
  bool driving_ = false;
  double v_ = 0.0, w_ = 0.0;
  std::vector<std::uint8_t> buffer_;
  hal::AuctionWireSeq seq_;
  core::AuctionMessage inbound_;
  std::uint64_t malformed_ = 0;
  std::uint64_t received_ = 0;
  std::uint64_t sent_ = 0;
};

}  // namespace deltamap::sim
