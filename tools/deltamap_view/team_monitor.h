#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "daemon/exchange/exchange_types.h"
#include "daemon/exchange/map_mirror.h"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/pose_t.hpp"
#include "deltamap/robot_status_t.hpp"
#include "deltamap/sim_clock_t.hpp"
#include "simulator/world_server/truth_tiles.h"

// The brain of deltamap-view: everything the team says on LCM, turned into a picture and into
// figures against the world server's ground truth. Transport-agnostic (bytes in with their
// channel, tile requests out through an outbox), so tests feed it directly.
namespace deltamap::tools {

struct TeamMonitorOptions {
  std::string sim_prefix = "SIM";     // the world server's channel prefix (truth, clock)
  double error_period_s = 1.0;        // bins of the team-mean localisation error (eq. 5)
  double acceptance_period_s = 10.0;  // team time between acceptance-index samples
  double trace_step_m = 0.05;         // trace points at least this far apart
  double tile_highlight_s = 3.0;      // a tile that arrived is outlined this long (team time)
  // The robots' forgetting time C_t (mapping.time_map.forgetting_time_s): a mirrored time-map
  // value is drawn decayed by eq. 3 since its tile arrived (robots send tiles when their
  // tri-state changes or on request, not as the time-map fades).
  double forgetting_time_s = 600.0;
  daemon::MapMirrorOptions mirror = viewMirrorOptions();  // the robots' maps, as they send them
  // The mirror of a viewer: asks for a robot's whole map at once (320 tiles per request, every
  // 0.25 s), where a robot's own exchange asks in smaller steps.
  static daemon::MapMirrorOptions viewMirrorOptions();
  core::Status validate() const;
};

// One pose (estimated or true) at the team time it was heard.
struct PoseSample {
  double t_s = 0.0;                // team time (monitor's axis)
  core::TimestampUs stamp_us = 0;  // the robot's clock (the scan's stamp)
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;
  int tracking_state = 0;  // pose_t::TRACKING_*
  float match_quality = -1.0f;
};

// Localisation error of one scan (paper eq. 4): estimated vs true position of the same stamp.
struct ErrorSample {
  double t_s = 0.0;
  core::TimestampUs stamp_us = 0;
  double error_m = 0.0;
  int tracking_state = 0;
};

// Acceptance index (Birk & Carpin) of a robot's mirrored map against the ground truth.
struct AcceptanceSample {
  double t_s = 0.0;
  double index = 0.0;
  std::int64_t agree = 0, disagree = 0;
  int tiles_mirrored = 0;  // tiles of the robot's map the monitor holds (of tiles_total)
  int tiles_total = 0;
};

// A tile batch that arrived from a robot (for the picture).
struct TileArrival {
  double t_s = 0.0;
  int tile_x = 0, tile_y = 0, width_cells = 0, height_cells = 0;
};

// What the monitor knows of one robot.
struct MonitoredRobot {
  int id = -1;
  bool has_pose = false;
  PoseSample pose;  // newest DELTAMAP_R<id>_POSE
  bool has_truth = false;
  PoseSample truth;  // newest <prefix>_R<id>_TRUTH
  std::vector<cv::Point2d> trace, truth_trace;
  bool has_status = false;
  int mode = 0;  // robot_status_t::MODE_*
  float change_score = 0.0f;
  std::int32_t scans_stored = 0;
  std::vector<std::pair<std::string, std::int64_t>> counters;  // newest status
  std::vector<ErrorSample> errors;
  std::vector<AcceptanceSample> acceptance;
  std::deque<TileArrival> arrivals;    // newest last, pruned after tile_highlight_s
  std::vector<double> tile_arrival_s;  // per tile of its map: team time it last arrived (-1)
  // Pairing of poses and truths by stamp (each holds the other's unmatched recent samples).
  std::deque<PoseSample> unpaired_poses, unpaired_truths;
  // Counter by name (suffix match "x" or "*.x"); -1 when the status has none.
  std::int64_t counter(const std::string& name) const;
};

// Traffic of one (channel, sender).
struct Traffic {
  std::uint64_t messages = 0;
  std::uint64_t payload_bytes = 0;  // whole LCM messages (hash included)
  std::uint64_t wire_bytes = 0;     // + LCM header, channel name, UDP/IPv4 headers per fragment
  std::uint64_t foreign_type = 0;   // messages of no lcmtypes/ type (lcm-spy cannot decode
                                    // them), LCM's own LCM_SELF_TEST left out
};

// Bytes on the wire of one LCM message of payload_bytes on channel (small-message format: 8-byte
// header + channel + NUL; UDP 8 + IPv4 20 per 1500-byte-MTU fragment).
std::uint64_t wireBytes(const std::string& channel, std::size_t payload_bytes);

class TeamMonitor {
 public:
  static core::Result<std::unique_ptr<TeamMonitor>> create(const TeamMonitorOptions& options);
  ~TeamMonitor();
  TeamMonitor(const TeamMonitor&) = delete;
  TeamMonitor& operator=(const TeamMonitor&) = delete;

  // One LCM message of any channel (bad ones are counted by channel, never trusted). wall_us is
  // the monitor's own clock, used as team time until the world server's clock is heard.
  void onMessage(const std::string& channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs wall_us);
  // Samples the acceptance index when due and lets the mirror ask for missing tiles.
  void poll(core::TimestampUs wall_us);
  // Takes the next outgoing message (the mirror's tile requests, as header_t::OPERATOR_ID).
  bool pop(daemon::OutgoingMessage* message);

  // Team time: the world server's simulated time once SIM_CLOCK was heard, else wall seconds
  // since the first message.
  double teamTimeS() const;
  bool hasSimClock() const { return has_clock_; }
  float realTimeFactor() const { return real_time_factor_; }

  const std::map<int, MonitoredRobot>& robots() const { return robots_; }
  const daemon::MapMirror& mirror() const { return *mirror_; }
  const sim::TruthMapMirror& truth() const { return truth_; }
  const std::map<std::pair<std::string, int>, Traffic>& traffic() const { return traffic_; }
  // Messages that failed checked decoding, by channel.
  const std::map<std::string, std::uint64_t>& refused() const { return refused_; }
  // The ground truth as it was when the monitor first held all of it (before any change, when
  // the monitor starts with the world), and the acceptance index of that map against the truth
  // over time: what a robot that never updated its map would score.
  bool hasInitialTruth() const { return has_initial_truth_; }
  const std::vector<AcceptanceSample>& initialTruthAcceptance() const { return m0_acceptance_; }
  // Robot id's mirrored map as a tri-state grid; false when none (or no geometry yet).
  bool robotMap(int id, core::TriStateGrid* out) const;
  // Samples the acceptance index of every robot whose whole map is mirrored (and of the
  // initial truth) now; also done every acceptance_period_s.
  void sampleAcceptance();

  // Team-mean localisation error (eq. 5 with r = 1) per error_period_s bin: rows of
  // (bin start, per-robot mean error or NaN, team mean over the robots with a sample).
  struct ErrorBin {
    double t_s = 0.0;
    std::vector<double> robot_mean_m;  // in robots() order
    double team_mean_m = 0.0;
  };
  std::vector<ErrorBin> errorBins() const;

  // The figures as files in dir: localization_error.csv (per scan, eq. 4),
  // localization_error_mean.csv (bins, eq. 5), acceptance_index.csv, bytes.csv (per channel
  // and sender), dispatch.csv (bytes per dispatch vs the whole map + time-map), and the plots
  // localization_error.png, acceptance_index.png.
  core::Status writeMetrics(const std::string& dir) const;
  // A few lines of summary (per robot: mean / max error, last acceptance index, bytes sent).
  std::vector<std::string> summary() const;
  // The picture: per robot its map (traces, pose, arriving tiles, cells that differ from the
  // truth in red) above its time-map, and the truth with every robot; panel_px wide panels.
  cv::Mat render(int panel_px) const;

  // Bytes of a whole map + time-map of this geometry in map_tiles_t batches, raw (1.25 bytes a
  // cell) and as the codec compresses robot id's mirrored map now (what the paper's
  // whole-map dispatch would send). False when the robot's map is not mirrored yet.
  bool wholeMapBytes(int id, std::uint64_t* raw_bytes, std::uint64_t* compressed_bytes) const;

 private:
  explicit TeamMonitor(const TeamMonitorOptions& options,
                       std::unique_ptr<daemon::MapMirror> mirror);
  MonitoredRobot& robot(int id);
  void onPose(MonitoredRobot* r, const deltamap::pose_t& pose, bool truth);
  void pair(MonitoredRobot* r);
  core::TimestampUs monitorClockUs() const;

  TeamMonitorOptions options_;
  std::unique_ptr<daemon::MapMirror> mirror_;
  sim::TruthMapMirror truth_;
  std::map<int, MonitoredRobot> robots_;
  std::map<std::pair<std::string, int>, Traffic> traffic_;
  std::map<std::string, std::uint64_t> refused_;
  bool has_clock_ = false;
  core::TimestampUs sim_time_us_ = 0;
  float real_time_factor_ = 0.0f;
  bool has_wall_start_ = false;
  core::TimestampUs wall_start_us_ = 0;
  core::TimestampUs wall_now_us_ = 0;
  double next_acceptance_s_ = 0.0;
  bool has_initial_truth_ = false;
  core::TriStateGrid initial_truth_;
  std::vector<AcceptanceSample> m0_acceptance_;
  std::string truth_tiles_channel_;
  std::string truth_pose_prefix_;  // "<prefix>_R"
  std::string clock_channel_;
  // Reused decode buffers.
  deltamap::pose_t pose_msg_;
  deltamap::robot_status_t status_msg_;
  deltamap::map_tiles_t tiles_msg_;
  deltamap::sim_clock_t clock_msg_;
  std::vector<std::uint8_t> scratch_;
};

}  // namespace deltamap::tools
