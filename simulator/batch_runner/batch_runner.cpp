#include "simulator/batch_runner/batch_runner.h"

#include <yaml-cpp/yaml.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "hal/files/map_png.h"
#include "hal/files/ros_map.h"
#include "hal/interfaces/clock.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"
#include "simulator/batch_runner/coverage_record.h"
#include "simulator/batch_runner/robot_brain.h"
#include "simulator/dynamics/diff_drive.h"
#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/sim_hal/sim_clock.h"
#include "simulator/sim_hal/sim_devices.h"
#include "simulator/sim_hal/sim_network.h"
#include "simulator/world/forklift.h"
#include "simulator/world/world.h"
#include "simulator/world_server/team_world.h"

namespace deltamap::sim {
namespace {

using core::Status;
using core::TimestampUs;

constexpr std::size_t kMaxTracePoints = 8192;  // per robot and trace, for the PNG
// Deadline of the end-to-end score: a change seen by a robot must be in its map this soon.
constexpr double kChangeDeadlineS = 60.0;

Status ioError(const std::string& message) { return Status(core::StatusCode::kIoError, message); }

// A robot's link to the simulated network.
class RobotPeerLink final : public PeerLink {
 public:
  RobotPeerLink(SimNetwork* network, int self, const TimestampUs* now_us)
      : network_(network), self_(self), now_us_(now_us) {}
  bool send(int to, const std::uint8_t* data, std::size_t size) override {
    return network_->send(self_, to, data, size, *now_us_);
  }
  int broadcast(const std::uint8_t* data, std::size_t size) override {
    return network_->broadcast(self_, data, size, *now_us_);
  }
  int publish(const char* channel, const std::uint8_t* data, std::size_t size) override {
    return network_->broadcast(self_, channel, data, size, *now_us_);
  }

 private:
  SimNetwork* network_;
  int self_;
  const TimestampUs* now_us_;
};

// Everything simulated about one robot, plus its brain and its records.
struct SimRobot {
  RobotSpec spec;
  TeamRobot* hw = nullptr;  // dynamics, encoders, firmware, laser, clock (TeamWorld's)
  SimLaserScanner laser_device;
  SimMobileBase base;
  std::unique_ptr<RobotPeerLink> link;
  std::unique_ptr<RobotBrain> brain;
  ChangeObserver observer;
  std::unique_ptr<ChangeMapScorer> scorer;  // seen changes in the map within the deadline
  // The same verdict with "observed since the change" taken from the laser's true rays (a
  // time-map traced at the true pose) instead of the robot's own time-map, which merges
  // also write: a cross-check that the robot's beliefs do not choose the judged cells.
  std::unique_ptr<core::TimeMap> laser_seen;
  std::unique_ptr<core::ScanInserter> laser_seen_inserter;
  std::unique_ptr<ChangeMapScorer> scorer_laser;
  TimestampUs laser_seen_stamp_us = 0;
  core::Odometry last_odometry;
  std::FILE* csv = nullptr;
  std::vector<cv::Point2d> gt_trace;  // bounded: decimated when full (memory stays flat)
  std::vector<cv::Point2d> est_trace;
  long trace_stride = 1;  // record every trace_stride-th sample
  long trace_counter = 0;
  double error_sum = 0.0;
  double error_max = 0.0;
  double error_last = 0.0;
  long error_samples = 0;
  double distance_m = 0.0;
  int stall_events = 0;
  bool was_stalled = false;
  double last_acceptance = -1.0;
  core::Pose2 last_pose;
  // (t_s, value) every acceptance period, for plots.png (bounded by duration / period).
  std::vector<cv::Point2d> error_series;
  std::vector<cv::Point2d> acceptance_series;
  // Slips that last (encoders.slip_model traction): one row per event, for slips_<robot>.csv.
  std::string slips_csv;
  std::uint64_t slip_events = 0;
};

// Progress bar with speed-up and ETA on stderr, redrawn at most 4 times per wall second.
class ProgressBar {
 public:
  ProgressBar(bool enabled, int run_index, int run_count, double total_s)
      : enabled_(enabled),
        tty_(isatty(STDERR_FILENO) != 0),
        run_index_(run_index),
        run_count_(run_count),
        total_s_(total_s) {
    start_us_ = wall_.now();
    last_us_ = start_us_ - 1000000;
  }
  void update(double sim_s, bool force) {
    if (!enabled_) return;
    const TimestampUs now = wall_.now();
    // Redrawn in place on a terminal; one line every 30 s into a log file.
    if (!force && now - last_us_ < (tty_ ? 250000 : 30000000)) return;
    last_us_ = now;
    const double wall_s = core::usToSeconds(now - start_us_);
    const double frac = std::clamp(sim_s / total_s_, 0.0, 1.0);
    const double speed = wall_s > 0.0 ? sim_s / wall_s : 0.0;
    const double eta = speed > 0.0 ? (total_s_ - sim_s) / speed : 0.0;
    constexpr int kWidth = 30;
    char bar[kWidth + 1];
    const int filled = static_cast<int>(frac * kWidth);
    for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
    bar[kWidth] = '\0';
    char sim_txt[64], total_txt[64], eta_txt[64];
    hms(sim_s, sim_txt);
    hms(total_s_, total_txt);
    hms(eta, eta_txt);
    std::fprintf(stderr, "%srun %d/%d [%s] %5.1f%%  sim %s / %s  %6.0fx  ETA %s ", tty_ ? "\r" : "",
                 run_index_ + 1, run_count_, bar, 100.0 * frac, sim_txt, total_txt, speed, eta_txt);
    if (force || !tty_) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }
  double wallSeconds() const { return core::usToSeconds(wall_.now() - start_us_); }

 private:
  static void hms(double s, char* out) {
    const long t = static_cast<long>(std::max(0.0, s));
    std::snprintf(out, 64, "%02ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  }
  hal::SteadyClock wall_;  // wall time only for the progress display and the speed-up figure
  bool enabled_;
  bool tty_;
  int run_index_, run_count_;
  double total_s_;
  TimestampUs start_us_ = 0, last_us_ = 0;
};

core::ProbabilityGrid timeMapToProbability(const core::TimeMap& tm) {
  // Reliability 1 → 100 (black, like the paper's Fig. 3), 0 → 0 (white).
  core::ProbabilityGrid p;
  p.geometry = tm.geometry();
  p.cells.resize(p.geometry.cellCount());
  for (std::int64_t i = 0; i < p.geometry.cellCount(); ++i) {
    p.cells[i] = static_cast<std::int8_t>(std::lround(100.0 * std::clamp(tm.value(i), 0.0, 1.0)));
  }
  return p;
}

Status saveRobotMaps(const SimRobot& r, const std::string& dir, const std::string& suffix) {
  if (const core::OccupancyGrid* map = r.brain->map()) {
    core::ProbabilityGrid p;
    map->toProbability(&p);
    const std::string base = dir + "/robot_" + r.spec.name + "_map" + suffix;
    Status s = hal::saveRosMap(base + ".yaml", p);
    if (!s) return s;
    s = hal::saveMapPng(base + ".png", p);
    if (!s) return s;
  }
  if (const core::TimeMap* tm = r.brain->timeMap()) {
    const std::string base = dir + "/robot_" + r.spec.name + "_timemap" + suffix;
    Status s = hal::saveRosMap(base + ".yaml", timeMapToProbability(*tm), hal::RosMapMode::kScale);
    if (!s) return s;
    s = hal::saveTimeMapPng(base + ".png", *tm);
    if (!s) return s;
  }
  return Status::ok();
}

// The world (static part black, containers green as in the paper's Fig. 4) with every robot's
// ground-truth trace (solid) and estimated trace (thin), start (circle) and end (disk).
// One panel of plots.png: each robot's series as a line, axes with a few ticks, a legend.
void drawPanel(cv::Mat* img, const cv::Rect& area, const std::string& title,
               const std::vector<std::unique_ptr<SimRobot>>& robots,
               std::vector<cv::Point2d> SimRobot::*series, double t_max) {
  double y_min = 1e300, y_max = -1e300;
  for (const auto& r : robots) {
    for (const auto& p : (*r).*series) {
      y_min = std::min(y_min, p.y);
      y_max = std::max(y_max, p.y);
    }
  }
  if (y_min > y_max) return;
  if (y_max - y_min < 1e-6) y_max = y_min + 1e-3;
  const double pad = 0.05 * (y_max - y_min);
  y_min -= pad;
  y_max += pad;
  const int left = area.x + 70, right = area.x + area.width - 20;
  const int top = area.y + 30, bottom = area.y + area.height - 40;
  const cv::Scalar ink(40, 40, 40);
  cv::rectangle(*img, cv::Point(left, top), cv::Point(right, bottom), ink, 1);
  cv::putText(*img, title, cv::Point(left, top - 10), cv::FONT_HERSHEY_SIMPLEX, 0.55, ink, 1,
              cv::LINE_AA);
  auto X = [&](double t) { return left + static_cast<int>((right - left) * t / t_max); };
  auto Y = [&](double v) {
    return bottom - static_cast<int>((bottom - top) * (v - y_min) / (y_max - y_min));
  };
  char label[64];
  for (int k = 0; k <= 4; ++k) {
    const double v = y_min + (y_max - y_min) * k / 4.0;
    std::snprintf(label, sizeof(label), "%.3g", v);
    cv::putText(*img, label, cv::Point(area.x + 5, Y(v) + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1,
                cv::LINE_AA);
    const double t = t_max * k / 4.0;
    std::snprintf(label, sizeof(label), "%.0f s", t);
    cv::putText(*img, label, cv::Point(X(t) - 20, bottom + 18), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink,
                1, cv::LINE_AA);
  }
  static const cv::Scalar colours[] = {
      {200, 60, 30}, {30, 150, 30}, {30, 60, 200}, {150, 30, 150}, {30, 150, 150}};
  int index = 0;
  for (const auto& r : robots) {
    const cv::Scalar c = colours[index % 5];
    const auto& pts = (*r).*series;
    for (std::size_t k = 1; k < pts.size(); ++k) {
      cv::line(*img, cv::Point(X(pts[k - 1].x), Y(pts[k - 1].y)),
               cv::Point(X(pts[k].x), Y(pts[k].y)), c, 2, cv::LINE_AA);
    }
    cv::putText(*img, r->spec.name, cv::Point(right - 60, top + 20 + 18 * index),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, c, 1, cv::LINE_AA);
    ++index;
  }
}

// plots.png: localization error (eq. 4) and acceptance index against the ground truth over time.
Status savePlotsPng(const std::vector<std::unique_ptr<SimRobot>>& robots, double t_max,
                    const std::string& path) {
  cv::Mat img(600, 900, CV_8UC3, cv::Scalar(255, 255, 255));
  const double t = std::max(t_max, 1.0);
  drawPanel(&img, cv::Rect(0, 0, 900, 300), "localization error [m] (eq. 4)", robots,
            &SimRobot::error_series, t);
  drawPanel(&img, cv::Rect(0, 300, 900, 300), "acceptance index vs ground truth", robots,
            &SimRobot::acceptance_series, t);
  if (!cv::imwrite(path, img)) return ioError("cannot write " + path);
  return Status::ok();
}

// The fork-lift body's footprint centre over the run (bounded like the robots' traces).
struct ForkliftTrace {
  std::vector<cv::Point2d> points;
  long stride = 1;
  long counter = 0;
  void add(double x, double y) {
    if (counter++ % stride != 0) return;
    if (points.size() >= kMaxTracePoints) {
      for (std::size_t j = 0; 2 * j < points.size(); ++j) points[j] = points[2 * j];
      points.resize((points.size() + 1) / 2);
      stride *= 2;
    }
    points.emplace_back(x, y);
  }
};

Status saveTracesPng(const World& world, const std::vector<std::unique_ptr<SimRobot>>& robots,
                     const Forklift& forklift, const ForkliftTrace& forklift_trace, double scale,
                     const std::string& path) {
  const core::GridGeometry& g = world.geometry();
  const int w = std::max(1, static_cast<int>(std::lround(g.width() * scale)));
  const int h = std::max(1, static_cast<int>(std::lround(g.height() * scale)));
  cv::Mat cells(g.height(), g.width(), CV_8UC3);
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      const std::int64_t i = g.linear({cx, cy});
      const bool occ = world.truth().cells[i] != static_cast<std::uint8_t>(core::CellState::kFree);
      const bool stat =
          world.staticPart().cells[i] != static_cast<std::uint8_t>(core::CellState::kFree);
      cv::Vec3b c = !occ   ? cv::Vec3b(255, 255, 255)
                    : stat ? cv::Vec3b(40, 40, 40)
                           : cv::Vec3b(60, 170, 60);
      cells.at<cv::Vec3b>(g.height() - 1 - cy, cx) = c;  // image row 0 = top = max y
    }
  }
  cv::Mat img;
  cv::resize(cells, img, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);
  const cv::Scalar colours[] = {{200, 60, 30},  {30, 60, 220},  {200, 30, 200},
                                {20, 160, 220}, {120, 120, 20}, {90, 20, 140}};
  auto toPixel = [&](const cv::Point2d& p) {
    double gx, gy;
    g.worldToGrid(p.x, p.y, &gx, &gy);
    return cv::Point(static_cast<int>(std::lround(gx * scale)),
                     static_cast<int>(std::lround(h - gy * scale)));
  };
  if (forklift.isBody()) {
    // The fork-lift's way (grey), its footprint at the end (orange) and its dock (square).
    const cv::Scalar grey(150, 150, 150), orange(0, 140, 255);
    std::vector<cv::Point> pts;
    for (const auto& p : forklift_trace.points) pts.push_back(toPixel(p));
    if (pts.size() > 1) cv::polylines(img, pts, false, grey, 1, cv::LINE_AA);
    OrientedBox boxes[2];
    const int n = forklift.boxes(boxes);
    for (int b = 0; b < n; ++b) {
      const OrientedBox& o = boxes[b];
      const double c = std::cos(o.theta_rad), s = std::sin(o.theta_rad);
      std::vector<cv::Point> corners;
      for (const auto& [u, v] : {std::pair{1.0, 1.0}, {1.0, -1.0}, {-1.0, -1.0}, {-1.0, 1.0}}) {
        const double px = o.x_m + u * o.half_length_m * c - v * o.half_width_m * s;
        const double py = o.y_m + u * o.half_length_m * s + v * o.half_width_m * c;
        corners.push_back(toPixel({px, py}));
      }
      cv::fillConvexPoly(img, corners, orange, cv::LINE_AA);
    }
    const cv::Point d = toPixel({forklift.dock().x_m, forklift.dock().y_m});
    cv::rectangle(img, d - cv::Point(6, 6), d + cv::Point(6, 6), orange, 2, cv::LINE_AA);
  }
  for (std::size_t k = 0; k < robots.size(); ++k) {
    const SimRobot& r = *robots[k];
    const cv::Scalar c = colours[k % 6];
    const cv::Scalar light = (c + cv::Scalar(255, 255, 255)) * 0.5;
    std::vector<cv::Point> pts;
    for (const auto& p : r.est_trace) pts.push_back(toPixel(p));
    if (pts.size() > 1) cv::polylines(img, pts, false, light, 1, cv::LINE_AA);
    pts.clear();
    for (const auto& p : r.gt_trace) pts.push_back(toPixel(p));
    if (pts.size() > 1) cv::polylines(img, pts, false, c, 2, cv::LINE_AA);
    if (!pts.empty()) {
      cv::circle(img, pts.front(), 6, c, 2, cv::LINE_AA);
      cv::circle(img, pts.back(), 6, c, cv::FILLED, cv::LINE_AA);
      cv::putText(img, r.spec.name, pts.back() + cv::Point(8, -8), cv::FONT_HERSHEY_SIMPLEX, 0.6, c,
                  2, cv::LINE_AA);
    }
  }
  try {
    if (!cv::imwrite(path, img)) return ioError("cannot write " + path);
  } catch (const cv::Exception& e) {
    return ioError("cannot write " + path + ": " + e.what());
  }
  return Status::ok();
}

Status writeFile(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return ioError("cannot open " + path + " for writing");
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) return ioError("cannot write " + path);
  return Status::ok();
}

// Every tile of a map and time-map as the exchange would send them, packed into map_tiles_t
// batches: the encoded bytes of sending the whole map once (the paper's dispatch).
std::int64_t wholeMapWireBytes(const core::OccupancyGrid& map, const core::TimeMap& time_map) {
  hal::TileCodec codec;
  hal::TileBatchBuilder builder;
  const deltamap::header_t header{};
  const deltamap::map_geometry_t geometry = hal::toWireGeometry(map.geometry());
  const int tiles_x = hal::tilesAlong(map.geometry().width());
  const int tiles_y = hal::tilesAlong(map.geometry().height());
  std::int64_t bytes = 0;
  builder.reset(header, geometry);
  for (int t = 0; t < tiles_x * tiles_y; ++t) {
    hal::TileEntry entry;
    codec.encodeTile(map, time_map, t % tiles_x, t / tiles_x, 1, &entry);
    if (!builder.add(entry)) {
      bytes += builder.encodedSize();
      builder.reset(header, geometry);
      builder.add(entry);
    }
  }
  if (!builder.empty()) bytes += builder.encodedSize();
  return bytes;
}

// The exchange's traffic of one robot: bytes and messages by channel, dispatches and their
// size against sending the whole map + time-map, refusals by reason.
void emitExchange(YAML::Emitter& y, const RobotRunResult& rr) {
  const daemon::ExchangeCounters& c = rr.exchange;
  y << YAML::Key << "exchange" << YAML::Value << YAML::BeginMap;
  std::uint64_t tx_bytes = 0, tx_messages = 0, rx_bytes = 0;
  for (int i = 0; i < daemon::kExchangeChannelCount; ++i) {
    const auto ch = static_cast<daemon::ExchangeChannel>(i);
    const daemon::ChannelCounters& cc = c.channel[static_cast<std::size_t>(i)];
    y << YAML::Key << (std::string("tx_") + daemon::exchangeChannelShortName(ch)) << YAML::Value
      << YAML::Flow << YAML::BeginMap << YAML::Key << "messages" << YAML::Value << cc.messages_sent
      << YAML::Key << "bytes" << YAML::Value << cc.bytes_sent << YAML::EndMap;
    tx_bytes += cc.bytes_sent;
    tx_messages += cc.messages_sent;
    rx_bytes += cc.bytes_received;
  }
  y << YAML::Key << "tx_messages" << YAML::Value << tx_messages;
  y << YAML::Key << "tx_bytes" << YAML::Value << tx_bytes;
  y << YAML::Key << "rx_bytes" << YAML::Value << rx_bytes;
  y << YAML::Key << "dispatches" << YAML::Value << c.dispatches;
  y << YAML::Key << "dispatch_bytes" << YAML::Value << c.dispatch_bytes;
  y << YAML::Key << "tiles_dispatched" << YAML::Value << c.tiles_dispatched;
  const double mean = c.dispatches > 0 ? double(c.dispatch_bytes) / double(c.dispatches) : 0.0;
  y << YAML::Key << "mean_dispatch_bytes" << YAML::Value << mean;
  y << YAML::Key << "whole_map_wire_bytes" << YAML::Value << rr.whole_map_wire_bytes;
  y << YAML::Key << "whole_map_raw_bytes" << YAML::Value << rr.whole_map_raw_bytes;
  y << YAML::Key << "mean_dispatch_vs_whole_map_wire" << YAML::Value
    << (rr.whole_map_wire_bytes > 0 ? mean / double(rr.whole_map_wire_bytes) : 0.0);
  y << YAML::Key << "mean_dispatch_vs_whole_map_raw" << YAML::Value
    << (rr.whole_map_raw_bytes > 0 ? mean / double(rr.whole_map_raw_bytes) : 0.0);
  y << YAML::Key << "dispatches_held" << YAML::Value << c.dispatches_held;
  y << YAML::Key << "tiles_resent" << YAML::Value << c.tiles_resent;
  y << YAML::Key << "digests_sent" << YAML::Value << c.digests_sent;
  y << YAML::Key << "requests_sent" << YAML::Value << c.requests_sent;
  y << YAML::Key << "requests_answered" << YAML::Value << c.requests_answered;
  y << YAML::Key << "disagreement_replies" << YAML::Value << c.disagreement_replies;
  y << YAML::Key << "tiles_received" << YAML::Value << c.tiles_received;
  y << YAML::Key << "tiles_changed_map" << YAML::Value << c.tiles_changed_map;
  y << YAML::Key << "cells_changed" << YAML::Value << c.cells_changed;
  y << YAML::Key << "peer_restarts" << YAML::Value << c.peer_restarts;
  y << YAML::Key << "outbox_full" << YAML::Value << c.outbox_full;
  y << YAML::Key << "refused" << YAML::Value << YAML::BeginMap;
  for (int i = 0; i < daemon::kRefuseReasonCount; ++i) {
    y << YAML::Key << daemon::refuseReasonName(static_cast<daemon::RefuseReason>(i)) << YAML::Value
      << c.refused[static_cast<std::size_t>(i)];
  }
  y << YAML::EndMap << YAML::EndMap;
}

void emitRunResult(YAML::Emitter& y, const RunResult& r) {
  y << YAML::BeginMap;
  y << YAML::Key << "seed" << YAML::Value << r.seed;
  y << YAML::Key << "simulated_s" << YAML::Value << r.simulated_s;
  y << YAML::Key << "wall_s" << YAML::Value << r.wall_s;
  y << YAML::Key << "speed_up" << YAML::Value << r.speed_up;
  y << YAML::Key << "changes" << YAML::Value << r.changes;
  y << YAML::Key << "containers_added" << YAML::Value << r.containers_added;
  y << YAML::Key << "containers_removed" << YAML::Value << r.containers_removed;
  y << YAML::Key << "forklift_skipped" << YAML::Value << r.forklift_skipped;
  if (r.forklift_body) {
    y << YAML::Key << "forklift" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "jobs" << YAML::Value << r.forklift.jobs;
    y << YAML::Key << "aborted" << YAML::Value << r.forklift.aborted;
    y << YAML::Key << "dock_visits" << YAML::Value << r.forklift.dock_visits;
    y << YAML::Key << "distance_m" << YAML::Value << r.forklift.distance_m;
    y << YAML::Key << "stops_for_robots" << YAML::Value << r.forklift.stops;
    y << YAML::Key << "waiting_s" << YAML::Value << r.forklift.waiting_s;
    y << YAML::EndMap;
  }
  y << YAML::Key << "robots" << YAML::Value << YAML::BeginSeq;
  for (const RobotRunResult& rr : r.robots) {
    y << YAML::BeginMap;
    y << YAML::Key << "name" << YAML::Value << rr.name;
    y << YAML::Key << "brain" << YAML::Value << rr.brain;
    y << YAML::Key << "mean_error_m" << YAML::Value << rr.mean_error_m;
    y << YAML::Key << "max_error_m" << YAML::Value << rr.max_error_m;
    y << YAML::Key << "final_error_m" << YAML::Value << rr.final_error_m;
    y << YAML::Key << "distance_m" << YAML::Value << rr.distance_m;
    y << YAML::Key << "stall_events" << YAML::Value << rr.stall_events;
    y << YAML::Key << "changes_touched" << YAML::Value << rr.changes_touched;
    y << YAML::Key << "changes_seen" << YAML::Value << rr.changes_seen;
    y << YAML::Key << "changes_scored" << YAML::Value << rr.changes_scored;
    y << YAML::Key << "changes_mapped_within_60s" << YAML::Value << rr.changes_mapped;
    y << YAML::Key << "changes_mapped_within_60s_strict" << YAML::Value << rr.changes_mapped_strict;
    y << YAML::Key << "changes_mapped_within_60s_laser_observed" << YAML::Value
      << rr.changes_mapped_laser_observed;
    y << YAML::Key << "map_cells_changed" << YAML::Value << rr.cells_changed;
    y << YAML::Key << "false_changes" << YAML::Value << rr.false_changes;
    y << YAML::Key << "false_change_ratio" << YAML::Value
      << (rr.cells_changed > 0 ? double(rr.false_changes) / double(rr.cells_changed) : 0.0);
    y << YAML::Key << "false_changes_tolerant" << YAML::Value << rr.false_changes_tolerant;
    y << YAML::Key << "false_change_ratio_tolerant" << YAML::Value
      << (rr.cells_changed > 0 ? double(rr.false_changes_tolerant) / double(rr.cells_changed)
                               : 0.0);
    y << YAML::Key << "stale_cells" << YAML::Value << rr.stale_cells;
    y << YAML::Key << "final_acceptance" << YAML::Value << rr.final_acceptance;
    if (rr.has_exchange) emitExchange(y, rr);
    y << YAML::EndMap;
  }
  y << YAML::EndSeq << YAML::EndMap;
}

}  // namespace

Status saveLayoutPng(const Scenario& scenario, std::uint64_t seed, const std::string& path,
                     double scale) {
  auto team_or = TeamWorld::create(scenario, seed);
  if (!team_or) return team_or.status();
  const TeamWorld& team = **team_or;
  const World& world = team.world();
  const core::GridGeometry& g = world.geometry();
  cv::Mat cells(g.height(), g.width(), CV_8UC3, cv::Scalar(255, 255, 255));
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      if (world.staticPart().cells[g.linear({cx, cy})] !=
          static_cast<std::uint8_t>(core::CellState::kFree)) {
        cells.at<cv::Vec3b>(g.height() - 1 - cy, cx) = cv::Vec3b(40, 40, 40);
      }
    }
  }
  const Forklift& forklift = team.forklift();
  for (int s = 0; s < world.slotCount(); ++s) {
    const core::CellWindow& w = world.slotWindow(s);
    const bool changeable = world.slot(s).forklift_access &&
                            (!forklift.isBody() || forklift.planner()->lane(s).reachable);
    const cv::Vec3b colour = !changeable           ? cv::Vec3b(150, 150, 150)
                             : world.slotFilled(s) ? cv::Vec3b(60, 170, 60)
                                                   : cv::Vec3b(190, 235, 190);
    for (int cy = w.y0; cy < w.y1; ++cy) {
      for (int cx = w.x0; cx < w.x1; ++cx) cells.at<cv::Vec3b>(g.height() - 1 - cy, cx) = colour;
    }
  }
  cv::Mat img;
  const int width = std::max(1, static_cast<int>(std::lround(g.width() * scale)));
  const int height = std::max(1, static_cast<int>(std::lround(g.height() * scale)));
  cv::resize(cells, img, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
  auto toPixel = [&](double x, double y) {
    double gx, gy;
    g.worldToGrid(x, y, &gx, &gy);
    return cv::Point(static_cast<int>(std::lround(gx * scale)),
                     static_cast<int>(std::lround(height - gy * scale)));
  };
  const double px_per_m = scale / g.resolution();
  if (forklift.isBody()) {
    for (int s = 0; s < world.slotCount(); ++s) {
      const SlotLane& lane = forklift.planner()->lane(s);
      if (!lane.reachable || !world.slot(s).forklift_access) continue;
      const cv::Scalar colour =
          lane.front.empty() ? cv::Scalar(120, 120, 120) : cv::Scalar(220, 120, 30);
      const double tick = 0.4;
      const cv::Point a = toPixel(lane.approach.x_m, lane.approach.y_m);
      const cv::Point b = toPixel(lane.approach.x_m + tick * std::cos(lane.approach.theta_rad),
                                  lane.approach.y_m + tick * std::sin(lane.approach.theta_rad));
      cv::line(img, a, b, colour, 1, cv::LINE_AA);
    }
    const cv::Point d = toPixel(forklift.dock().x_m, forklift.dock().y_m);
    const int half = std::max(3, static_cast<int>(0.6 * px_per_m));
    cv::rectangle(img, d - cv::Point(half, half), d + cv::Point(half, half),
                  cv::Scalar(0, 140, 255), 2, cv::LINE_AA);
  }
  for (const RobotSpec& r : scenario.robots) {
    const cv::Point c = toPixel(r.start.x_m, r.start.y_m);
    const int radius = std::max(3, static_cast<int>(0.25 * px_per_m));
    cv::circle(img, c, radius, cv::Scalar(30, 30, 220), 2, cv::LINE_AA);
    cv::line(img, c,
             toPixel(r.start.x_m + 0.6 * std::cos(r.start.theta_rad),
                     r.start.y_m + 0.6 * std::sin(r.start.theta_rad)),
             cv::Scalar(30, 30, 220), 2, cv::LINE_AA);
    cv::putText(img, r.name, c + cv::Point(radius + 2, -radius - 2), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(30, 30, 220), 1, cv::LINE_AA);
  }
  char caption[160];
  std::snprintf(caption, sizeof(caption), "%s: %.1f x %.1f m, %d slots (%d filled)",
                world.layout().name.c_str(), g.widthMeters(), g.heightMeters(), world.slotCount(),
                world.filledCount());
  cv::putText(img, caption, cv::Point(8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  try {
    if (!cv::imwrite(path, img)) return ioError("cannot write " + path);
  } catch (const cv::Exception& e) {
    return ioError("cannot write " + path + ": " + e.what());
  }
  return Status::ok();
}

Status runOnce(const Scenario& scenario, std::uint64_t seed, const std::string& run_dir,
               const RunnerOptions& options, RunResult* result, TeamSeries* series) {
  Status valid = scenario.validate();
  if (!valid) return valid;
  std::error_code ec;
  std::filesystem::create_directories(run_dir, ec);
  if (ec) return ioError("cannot create " + run_dir + ": " + ec.message());

  // World (optionally over a ROS map), forklift and the robots' simulated hardware.
  auto team_or = TeamWorld::create(scenario, seed);
  if (!team_or) return team_or.status();
  TeamWorld& team = **team_or;
  const World& world = team.world();
  const core::TriStateGrid& initial_truth = team.initialTruth();
  const Forklift& forklift = team.forklift();
  const int n = static_cast<int>(scenario.robots.size());
  SimNetwork network(scenario.network, n, seed);
  TimestampUs now_us = 0;

  const double dt = scenario.physics_dt_s;
  const std::int64_t record_every = stepsOf(scenario.record_period_s, dt);
  const std::int64_t accept_every = stepsOf(scenario.acceptance_period_s, dt);
  const std::int64_t snapshot_every =
      scenario.snapshot_period_s > 0.0 ? stepsOf(scenario.snapshot_period_s, dt) : 0;
  const std::int64_t total_steps = std::llround(scenario.duration_s / dt);

  std::vector<std::unique_ptr<SimRobot>> robots;
  for (int i = 0; i < n; ++i) {
    const RobotSpec& spec = scenario.robots[i];
    auto r = std::make_unique<SimRobot>();
    r->spec = spec;
    r->hw = &team.robot(i);
    const std::uint64_t rs = seed * 1000003ULL + static_cast<std::uint64_t>(i) * 7919ULL;
    r->link = std::make_unique<RobotPeerLink>(&network, i, &now_us);
    r->scorer =
        std::make_unique<ChangeMapScorer>(kChangeDeadlineS, scenario.time_map.forgetting_time_s);
    r->scorer_laser =
        std::make_unique<ChangeMapScorer>(kChangeDeadlineS, scenario.time_map.forgetting_time_s);
    core::TimeMapOptions seen_options = scenario.time_map;
    seen_options.initial_value = 0.0;  // nothing observed yet
    r->laser_seen = std::make_unique<core::TimeMap>(world.geometry(), seen_options);
    core::ScanInsertionOptions seen_rays;
    seen_rays.update_occupancy = false;
    r->laser_seen_inserter = std::make_unique<core::ScanInserter>(world.geometry(), seen_rays);
    r->gt_trace.reserve(kMaxTracePoints + 1);
    r->est_trace.reserve(kMaxTracePoints + 1);
    r->last_pose = spec.start;
    r->last_odometry = team.odometrySample(i);
    BrainContext ctx;
    ctx.robot_index = i;
    ctx.robot_count = n;
    ctx.robot_name = spec.name;
    ctx.role = spec.role;
    ctx.T_world_odom = spec.start;
    ctx.T_robot_laser = r->hw->laser->mount();
    ctx.initial_map = &initial_truth;
    ctx.truth = &world.truth();
    ctx.truth_pose = &r->hw->drive->state().pose;
    ctx.time_map = scenario.time_map;
    ctx.seed = rs + 3;
    ctx.peers = r->link.get();
    ctx.clock = &r->hw->clock;
    ctx.options = spec.brain_options;
    auto brain = BrainFactory::instance().create(spec.brain, ctx);
    if (!brain)
      return core::invalidArgument("robot " + spec.name + ": " + brain.status().message());
    r->brain = std::move(*brain);
    const std::string csv_path = run_dir + "/robot_" + spec.name + ".csv";
    r->csv = std::fopen(csv_path.c_str(), "wb");
    if (r->csv == nullptr) return ioError("cannot open " + csv_path);
    std::fprintf(r->csv,
                 "t_s,gt_x_m,gt_y_m,gt_theta_rad,est_x_m,est_y_m,est_theta_rad,error_m,"
                 "odom_x_m,odom_y_m,odom_theta_rad,stalled\n");
    robots.push_back(std::move(r));
  }
  struct CsvCloser {
    std::vector<std::unique_ptr<SimRobot>>* robots;
    ~CsvCloser() {
      for (auto& r : *robots) {
        if (r->csv != nullptr) std::fclose(r->csv);
        r->csv = nullptr;
      }
    }
  } closer{&robots};

  // The team's coverage against the ground truth (coverage.csv, coverage_team.yaml).
  TeamCoverageRecorder coverage(world.geometry(), scenario.time_map, n,
                                scenario.dynamics.robot_radius_m);
  std::vector<core::Pose2> true_poses(static_cast<std::size_t>(n));
  std::vector<const core::TimeMap*> robot_time_maps(static_cast<std::size_t>(n));
  auto sampleCoverage = [&]() {
    for (int i = 0; i < n; ++i) robot_time_maps[i] = robots[i]->brain->timeMap();
    coverage.sample(now_us, world.truth(), robot_time_maps);
  };

  std::vector<NetworkMessage> inbox;
  core::Scan scan;
  core::TriStateGrid scratch;

  std::string changes_csv = kChangesCsvHeader;
  std::string forklift_csv = "t_s,x_m,y_m,theta_rad,phase,loaded\n";
  ForkliftTrace forklift_trace;
  std::string acceptance_csv = "t_s,robot,agree,disagree,acceptance_index\n";
  char line[512];
  ProgressBar progress(options.progress, options.run_index, options.run_count, scenario.duration_s);

  auto record = [&](std::int64_t step) {
    const double t_s = core::usToSeconds(now_us);
    const int k = static_cast<int>(step / record_every);
    if (forklift.isBody()) {
      const core::Pose2& f = forklift.pose();
      std::snprintf(line, sizeof(line), "%.2f,%.3f,%.3f,%.4f,%s,%d\n", t_s, f.x_m, f.y_m,
                    f.theta_rad, forklift.phaseName(), forklift.loaded() ? 1 : 0);
      forklift_csv += line;
      forklift_trace.add(f.x_m, f.y_m);
    }
    for (auto& rp : robots) {
      SimRobot& r = *rp;
      const core::Pose2 gt = r.hw->drive->state().pose;
      const core::Pose2 est = r.brain->estimatedPose();
      const double e = localizationError(gt, est);
      r.error_sum += e;
      r.error_max = std::max(r.error_max, e);
      r.error_last = e;
      ++r.error_samples;
      if (series != nullptr) series->localization_error.add(k, t_s, e);
      std::fprintf(r.csv, "%.2f,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%.4f,%.4f,%.4f,%.5f,%d\n", t_s,
                   gt.x_m, gt.y_m, gt.theta_rad, est.x_m, est.y_m, est.theta_rad, e,
                   r.last_odometry.pose.x_m, r.last_odometry.pose.y_m,
                   r.last_odometry.pose.theta_rad, r.hw->drive->stalled() ? 1 : 0);
      if (r.trace_counter++ % r.trace_stride == 0) {
        if (r.gt_trace.size() >= kMaxTracePoints) {
          // Keep every other point and sample half as often from now on.
          for (std::size_t j = 0; 2 * j < r.gt_trace.size(); ++j) {
            r.gt_trace[j] = r.gt_trace[2 * j];
            r.est_trace[j] = r.est_trace[2 * j];
          }
          r.gt_trace.resize((r.gt_trace.size() + 1) / 2);
          r.est_trace.resize(r.gt_trace.size());
          r.trace_stride *= 2;
        }
        r.gt_trace.emplace_back(gt.x_m, gt.y_m);
        r.est_trace.emplace_back(est.x_m, est.y_m);
      }
    }
  };
  auto scoreMaps = [&](std::int64_t step) {
    const double t_s = core::usToSeconds(now_us);
    const int k = static_cast<int>(step / accept_every);
    for (auto& rp : robots) {
      const core::OccupancyGrid* map = rp->brain->map();
      if (map == nullptr || !map->geometry().sameAs(world.geometry())) continue;
      auto acc = mapAcceptance(*map, world.truth(), &scratch);
      if (!acc) continue;
      rp->last_acceptance = acc->index();
      rp->acceptance_series.emplace_back(t_s, acc->index());
      rp->error_series.emplace_back(
          t_s, localizationError(rp->hw->drive->state().pose, rp->brain->estimatedPose()));
      if (series != nullptr) series->acceptance.add(k, t_s, acc->index());
      std::snprintf(line, sizeof(line), "%.2f,%s,%lld,%lld,%.6f\n", t_s, rp->spec.name.c_str(),
                    static_cast<long long>(acc->agree), static_cast<long long>(acc->disagree),
                    acc->index());
      acceptance_csv += line;
    }
  };

  record(0);
  scoreMaps(0);
  sampleCoverage();
  for (std::int64_t step = 1; step <= total_steps; ++step) {
    // 1. Physics, encoders and firmware odometry of every robot, then the forklift.
    MapChange change;
    const bool changed = team.step(&change);
    now_us = team.nowUs();
    for (int i = 0; i < n; ++i) {
      SimRobot& r = *robots[i];
      const DiffDriveState& st = r.hw->drive->state();
      r.distance_m += std::hypot(st.pose.x_m - r.last_pose.x_m, st.pose.y_m - r.last_pose.y_m);
      r.last_pose = st.pose;
      true_poses[i] = st.pose;
      if (r.hw->drive->stalled() && !r.was_stalled) ++r.stall_events;
      if (r.hw->slip && r.hw->slip->events() != r.slip_events) {
        r.slip_events = r.hw->slip->events();
        std::snprintf(line, sizeof(line), "%.2f,%.3f,%.3f,%.3f,%.3f,%.3f\n",
                      core::usToSeconds(now_us), r.hw->slip->lastDurationS(),
                      1.0 - r.hw->slip->tractionLeft(), 1.0 - r.hw->slip->tractionRight(),
                      st.v_left_mps, st.v_right_mps);
        r.slips_csv += line;
      }
      r.was_stalled = r.hw->drive->stalled();
    }
    coverage.onStep(true_poses.data(), n);
    // 2. The forklift's change, if any, in the records.
    if (changed) {
      const int idx = static_cast<int>(forklift.log().size()) - 1;
      for (auto& r : robots) r->observer.addChange(idx, change);
      coverage.onWorldChange(world.slotWindow(change.slot), now_us);
      formatChangeRow(idx, change, line, sizeof(line));
      changes_csv += line;
    }
    // 3. Sensors through the simulated HAL.
    for (int i = 0; i < n; ++i) {
      SimRobot& r = *robots[i];
      const bool odo_due = team.odometryDue();
      const bool laser_due = team.laserDue(i);
      if (odo_due) {
        r.base.deliver(team.odometrySample(i));
        hal::BaseStatus status = r.base.status();
        status.left_stall = status.right_stall = r.hw->drive->stalled();
        r.base.setStatus(status);
      }
      if (laser_due) {
        team.simulateScan(i, &scan);
        const core::Pose2 T_world_laser = r.hw->drive->state().pose.compose(r.hw->laser->mount());
        r.observer.onScan(T_world_laser, scan, now_us);
        if (r.laser_seen_stamp_us > 0) {
          r.laser_seen->step(core::usToSeconds(now_us - r.laser_seen_stamp_us));
        }
        r.laser_seen_stamp_us = now_us;
        r.laser_seen_inserter->insert(T_world_laser, scan, nullptr, r.laser_seen.get());
        coverage.onScan(T_world_laser, scan, now_us);
        r.laser_device.deliver(scan);
      }
      // 4. The robot's software: drain the HAL, run the brain, send its command back.
      if (!odo_due && !laser_due) continue;
      core::Odometry odometry;
      while (r.base.next(&odometry, 0).isOk()) {
        r.last_odometry = odometry;
        r.brain->onOdometry(odometry);
      }
      if (r.base.status().left_stall || r.base.status().right_stall) r.brain->onStall();
      while (r.laser_device.next(&scan, 0).isOk()) r.brain->onScan(scan, r.last_odometry);
      network.receive(i, now_us, &inbox);
      for (const NetworkMessage& m : inbox) {
        r.brain->onTeamMessage(m.from, m.channel.c_str(), m.bytes.data(), m.bytes.size());
      }
      double v = 0.0, w = 0.0;
      r.brain->velocityCommand(&v, &w);
      if (!r.base.command(v, w).isOk()) r.base.stop();
      team.command(i, r.base.commandedV(), r.base.commandedW());
    }
    // 5. Records, scores, snapshots, progress.
    if (step % record_every == 0) {
      record(step);
      for (auto& rp : robots) {
        const core::OccupancyGrid* map = rp->brain->map();
        const core::TimeMap* time_map = rp->brain->timeMap();
        if (map == nullptr || time_map == nullptr || !map->geometry().sameAs(world.geometry()))
          continue;
        rp->scorer->check(now_us, rp->observer.seenAt(), forklift.log(), world.geometry(),
                          world.truth(), *map, *time_map);
        rp->scorer_laser->check(now_us, rp->observer.seenAt(), forklift.log(), world.geometry(),
                                world.truth(), *map, *rp->laser_seen);
      }
    }
    if (step % accept_every == 0) {
      scoreMaps(step);
      sampleCoverage();
    }
    if (options.write_maps && snapshot_every > 0 && step % snapshot_every == 0 &&
        step != total_steps) {
      char suffix[32];
      std::snprintf(suffix, sizeof(suffix), "_t%06lld",
                    static_cast<long long>(std::llround(core::usToSeconds(now_us))));
      for (auto& r : robots) {
        Status s = saveRobotMaps(*r, run_dir, suffix);
        if (!s) return s;
      }
    }
    if ((step & 1023) == 0) progress.update(core::usToSeconds(now_us), false);
  }
  progress.update(core::usToSeconds(now_us), true);
  if (total_steps % accept_every != 0) {
    scoreMaps(total_steps);
    sampleCoverage();
  }

  // Outputs of the run.
  for (auto& r : robots) {
    if (std::fflush(r->csv) != 0) return ioError("cannot write robot CSV of " + r->spec.name);
  }
  Status s = writeFile(run_dir + "/changes.csv", changes_csv);
  if (!s) return s;
  s = writeFile(run_dir + "/acceptance.csv", acceptance_csv);
  if (!s) return s;
  if (forklift.isBody()) {
    s = writeFile(run_dir + "/forklift.csv", forklift_csv);
    if (!s) return s;
  }
  std::string seen_csv =
      "index,t_s,robot,seen_t_s,delay_s,touched_t_s,peak_altered_beams,total_altered_beams\n";
  for (std::size_t c = 0; c < forklift.log().size(); ++c) {
    for (auto& r : robots) {
      const auto& seen = r->observer.seenAt();
      const auto& touched = r->observer.touchedAt();
      const TimestampUs t_seen = c < seen.size() ? seen[c] : -1;
      const TimestampUs t_touched = c < touched.size() ? touched[c] : -1;
      const int peak = c < seen.size() ? r->observer.peakAlteredBeams()[c] : 0;
      const int total = c < seen.size() ? r->observer.totalAlteredBeams()[c] : 0;
      const double t_change = core::usToSeconds(forklift.log()[c].stamp_us);
      std::snprintf(line, sizeof(line), "%zu,%.2f,%s,%.2f,%.2f,%.2f,%d,%d\n", c, t_change,
                    r->spec.name.c_str(), t_seen >= 0 ? core::usToSeconds(t_seen) : -1.0,
                    t_seen >= 0 ? core::usToSeconds(t_seen) - t_change : -1.0,
                    t_touched >= 0 ? core::usToSeconds(t_touched) : -1.0, peak, total);
      seen_csv += line;
    }
  }
  s = writeFile(run_dir + "/changes_seen.csv", seen_csv);
  if (!s) return s;
  std::string mapped_csv =
      "index,robot,seen_t_s,checked_t_s,agree,disagree,mapped,agree_strict,disagree_strict,"
      "mapped_strict\n";
  for (auto& r : robots) {
    for (const ChangeScore& cs : r->scorer->scores()) {
      std::snprintf(line, sizeof(line), "%d,%s,%.2f,%.2f,%lld,%lld,%d,%lld,%lld,%d\n", cs.change,
                    r->spec.name.c_str(), cs.seen_s, cs.checked_s, static_cast<long long>(cs.agree),
                    static_cast<long long>(cs.disagree), cs.mapped ? 1 : 0,
                    static_cast<long long>(cs.agree_strict),
                    static_cast<long long>(cs.disagree_strict), cs.mapped_strict ? 1 : 0);
      mapped_csv += line;
    }
  }
  s = writeFile(run_dir + "/changes_mapped.csv", mapped_csv);
  if (!s) return s;
  for (auto& r : robots) {
    if (r->hw->slip) {
      s = writeFile(run_dir + "/slips_" + r->spec.name + ".csv",
                    "t_s,duration_s,loss_left,loss_right,v_left_mps,v_right_mps\n" + r->slips_csv);
      if (!s) return s;
    }
    const std::string audit = r->brain->auditCsv();
    if (!audit.empty()) {
      s = writeFile(run_dir + "/audit_" + r->spec.name + ".csv", audit);
      if (!s) return s;
    }
    for (const auto& [name, text] : r->brain->extraOutputs()) {
      s = writeFile(run_dir + "/" + name, text);
      if (!s) return s;
    }
  }
  s = writeFile(run_dir + "/coverage.csv", coverage.csv());
  if (!s) return s;
  s = writeFile(run_dir + "/coverage_team.yaml",
                coverage.summaryYaml(scenario.time_map.forgetting_time_s));
  if (!s) return s;
  if (options.write_maps &&
      !cv::imwrite(run_dir + "/coverage_age.png",
                   coverage.ageImage(world.truth(), scenario.time_map.forgetting_time_s))) {
    return ioError("cannot write " + run_dir + "/coverage_age.png");
  }
  if (options.write_maps) {
    for (auto& r : robots) {
      s = saveRobotMaps(*r, run_dir, "");
      if (!s) return s;
    }
    const core::ProbabilityGrid truth = core::toProbabilityGrid(world.truth());
    s = hal::saveRosMap(run_dir + "/world_truth.yaml", truth);
    if (!s) return s;
    s = hal::saveMapPng(run_dir + "/world_truth.png", truth);
    if (!s) return s;
    s = hal::saveRosMap(run_dir + "/world_initial.yaml", core::toProbabilityGrid(initial_truth));
    if (!s) return s;
    s = saveTracesPng(world, robots, forklift, forklift_trace, scenario.trace_png_scale,
                      run_dir + "/traces.png");
    if (!s) return s;
    s = savePlotsPng(robots, core::usToSeconds(now_us), run_dir + "/plots.png");
    if (!s) return s;
  }

  RunResult rr;
  rr.seed = seed;
  rr.simulated_s = core::usToSeconds(now_us);
  rr.wall_s = progress.wallSeconds();
  rr.speed_up = rr.wall_s > 0.0 ? rr.simulated_s / rr.wall_s : 0.0;
  rr.changes = static_cast<int>(forklift.log().size());
  for (const MapChange& c : forklift.log())
    (c.added ? rr.containers_added : rr.containers_removed)++;
  rr.forklift_skipped = forklift.skipped();
  rr.forklift_body = forklift.isBody();
  rr.forklift = forklift.stats();
  for (auto& r : robots) {
    RobotRunResult x;
    x.name = r->spec.name;
    x.brain = r->spec.brain;
    x.mean_error_m = r->error_samples > 0 ? r->error_sum / r->error_samples : 0.0;
    x.max_error_m = r->error_max;
    x.final_error_m = r->error_last;
    x.distance_m = r->distance_m;
    x.stall_events = r->stall_events;
    x.changes_seen = r->observer.seenCount();
    x.changes_touched = r->observer.touchedCount();
    x.changes_scored = static_cast<int>(r->scorer->scores().size());
    x.changes_mapped = r->scorer->mappedCount();
    x.changes_mapped_strict = r->scorer->mappedStrictCount();
    x.changes_mapped_laser_observed = r->scorer_laser->mappedCount();
    if (const core::OccupancyGrid* map = r->brain->map();
        map != nullptr && map->geometry().sameAs(world.geometry())) {
      const FalseChangeCount f =
          countFalseChanges(*map, initial_truth, world.truth(), forklift.log());
      x.cells_changed = f.changed;
      x.false_changes = f.false_changes;
      x.stale_cells = f.stale;
      x.false_changes_tolerant = f.false_changes_tolerant;
    }
    x.final_acceptance = r->last_acceptance;
    if (const daemon::ExchangeCounters* c = r->brain->exchangeCounters(); c != nullptr) {
      x.has_exchange = true;
      x.exchange = *c;
      if (const core::OccupancyGrid* map = r->brain->map(); map != nullptr) {
        x.whole_map_wire_bytes = wholeMapWireBytes(*map, *r->brain->timeMap());
        const std::int64_t cells = map->geometry().cellCount();
        x.whole_map_raw_bytes = (cells + 3) / 4 + cells;
      }
    }
    rr.robots.push_back(x);
  }
  YAML::Emitter y;
  y.SetDoublePrecision(6);
  y << YAML::BeginMap;
  y << YAML::Key << "scenario" << YAML::Value << scenario.name;
  y << YAML::Key << "source" << YAML::Value << scenario.source_path;
  y << YAML::Key << "layout" << YAML::Value << world.layout().name;
  y << YAML::Key << "duration_s" << YAML::Value << scenario.duration_s;
  y << YAML::Key << "result" << YAML::Value;
  emitRunResult(y, rr);
  y << YAML::EndMap;
  s = writeFile(run_dir + "/summary.yaml", std::string(y.c_str()) + "\n");
  if (!s) return s;
  if (result != nullptr) *result = rr;
  return Status::ok();
}

Status runScenario(const Scenario& scenario, const std::string& out_dir, bool progress,
                   std::vector<RunResult>* results) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return ioError("cannot create " + out_dir + ": " + ec.message());
  TeamSeries series;
  std::vector<RunResult> all;
  for (int k = 0; k < scenario.runs; ++k) {
    const std::uint64_t seed = scenario.seed + static_cast<std::uint64_t>(k);
    RunnerOptions options;
    options.progress = progress;
    options.run_index = k;
    options.run_count = scenario.runs;
    RunResult r;
    Status s =
        runOnce(scenario, seed, out_dir + "/run-" + std::to_string(seed), options, &r, &series);
    if (!s) return s;
    all.push_back(r);
  }
  Status s = writeFile(out_dir + "/localization_error_eq5.csv",
                       series.localization_error.toCsv("mean_error_m"));
  if (!s) return s;
  s = writeFile(out_dir + "/acceptance_mean.csv", series.acceptance.toCsv("mean_acceptance"));
  if (!s) return s;

  double err_sum = 0.0, err_max = 0.0, speed_sum = 0.0;
  int err_n = 0;
  for (const RunResult& r : all) {
    speed_sum += r.speed_up;
    for (const RobotRunResult& x : r.robots) {
      err_sum += x.mean_error_m;
      err_max = std::max(err_max, x.max_error_m);
      ++err_n;
    }
  }
  YAML::Emitter y;
  y.SetDoublePrecision(6);
  y << YAML::BeginMap;
  y << YAML::Key << "scenario" << YAML::Value << scenario.name;
  y << YAML::Key << "source" << YAML::Value << scenario.source_path;
  y << YAML::Key << "runs" << YAML::Value << scenario.runs;
  y << YAML::Key << "robots" << YAML::Value << static_cast<int>(scenario.robots.size());
  y << YAML::Key << "duration_s" << YAML::Value << scenario.duration_s;
  y << YAML::Key << "mean_localization_error_m" << YAML::Value
    << (err_n > 0 ? err_sum / err_n : 0.0);
  y << YAML::Key << "max_localization_error_m" << YAML::Value << err_max;
  y << YAML::Key << "mean_speed_up" << YAML::Value
    << (all.empty() ? 0.0 : speed_sum / static_cast<double>(all.size()));
  y << YAML::Key << "eq5_csv" << YAML::Value << "localization_error_eq5.csv";
  y << YAML::Key << "per_run" << YAML::Value << YAML::BeginSeq;
  for (const RunResult& r : all) emitRunResult(y, r);
  y << YAML::EndSeq << YAML::EndMap;
  s = writeFile(out_dir + "/summary.yaml", std::string(y.c_str()) + "\n");
  if (!s) return s;
  if (results != nullptr) *results = all;
  return Status::ok();
}

}  // namespace deltamap::sim
