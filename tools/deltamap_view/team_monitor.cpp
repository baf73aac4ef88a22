#include "tools/deltamap_view/team_monitor.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "core/grid/acceptance_index.h"
#include "deltamap/auction_call_t.hpp"
#include "deltamap/award_ack_t.hpp"
#include "deltamap/award_t.hpp"
#include "deltamap/bid_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "deltamap/laser_scan_t.hpp"
#include "deltamap/odometry_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "deltamap/velocity_command_t.hpp"
#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"
#include "simulator/world_server/truth_channels.h"
#include "tools/deltamap_view/plots.h"

namespace deltamap::tools {
namespace {

using core::Status;

constexpr std::size_t kMaxUnpaired = 64;  // poses waiting for their truth (and vice versa)
constexpr int kNoSender = -1000;          // traffic of messages too short to carry a header

Status ioError(const std::string& what) { return Status(core::StatusCode::kIoError, what); }

// header.sender_id of any deltamap message (8-byte hash, int16 schema, int32 sender).
int senderOf(const std::uint8_t* data, std::size_t size) {
  if (size < 14) return kNoSender;
  const std::uint8_t* s = data + 10;
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(s[0]) << 24 |
                                   static_cast<std::uint32_t>(s[1]) << 16 |
                                   static_cast<std::uint32_t>(s[2]) << 8 | s[3]);
}

// Parses "<prefix><id>_<suffix>" (prefix e.g. "DELTAMAP_R"); false for anything else.
bool parseRobotChannel(const std::string& channel, const std::string& prefix, int* id,
                       std::string* suffix) {
  if (channel.compare(0, prefix.size(), prefix) != 0) return false;
  std::size_t i = prefix.size();
  int value = 0, digits = 0;
  while (i < channel.size() && channel[i] >= '0' && channel[i] <= '9' && digits < 4) {
    value = value * 10 + (channel[i] - '0');
    ++i;
    ++digits;
  }
  if (digits == 0 || i >= channel.size() || channel[i] != '_') return false;
  *id = value;
  *suffix = channel.substr(i + 1);
  return true;
}

core::CellState stateOfCode(std::uint8_t code) {
  return code == deltamap::map_tiles_t::CELL_OCCUPIED ? core::CellState::kOccupied
         : code == deltamap::map_tiles_t::CELL_FREE   ? core::CellState::kFree
                                                      : core::CellState::kUnknown;
}

void appendTrace(std::vector<cv::Point2d>* trace, double x, double y, double step_m) {
  if (trace->empty() || std::hypot(trace->back().x - x, trace->back().y - y) >= step_m) {
    trace->emplace_back(x, y);
  }
}

const char* modeName(int mode) {
  switch (mode) {
    case deltamap::robot_status_t::MODE_STARTING:
      return "starting";
    case deltamap::robot_status_t::MODE_MONITORING:
      return "monitoring";
    case deltamap::robot_status_t::MODE_STORING:
      return "storing";
    case deltamap::robot_status_t::MODE_UPDATING:
      return "updating";
    case deltamap::robot_status_t::MODE_LOST:
      return "LOST";
    case deltamap::robot_status_t::MODE_FAULT:
      return "FAULT";
    default:
      return "?";
  }
}

std::string robotName(int id) { return "R" + std::to_string(id); }

// The type hash (first 8 bytes) of every deltamap message: what lcm-spy's jar can decode.
bool isDeltamapType(const std::uint8_t* data, std::size_t size) {
  if (size < 8) return false;
  std::uint64_t h = 0;
  for (int i = 0; i < 8; ++i) h = h << 8 | data[i];
  const auto hash = static_cast<std::int64_t>(h);
  static const std::int64_t kHashes[] = {
      static_cast<std::int64_t>(deltamap::auction_call_t::getHash()),
      static_cast<std::int64_t>(deltamap::award_ack_t::getHash()),
      static_cast<std::int64_t>(deltamap::award_t::getHash()),
      static_cast<std::int64_t>(deltamap::bid_t::getHash()),
      static_cast<std::int64_t>(deltamap::goal_t::getHash()),
      static_cast<std::int64_t>(deltamap::laser_scan_t::getHash()),
      static_cast<std::int64_t>(deltamap::map_tiles_t::getHash()),
      static_cast<std::int64_t>(deltamap::odometry_t::getHash()),
      static_cast<std::int64_t>(deltamap::pose_t::getHash()),
      static_cast<std::int64_t>(deltamap::robot_status_t::getHash()),
      static_cast<std::int64_t>(deltamap::sim_clock_t::getHash()),
      static_cast<std::int64_t>(deltamap::tile_digest_t::getHash()),
      static_cast<std::int64_t>(deltamap::tile_request_t::getHash()),
      static_cast<std::int64_t>(deltamap::velocity_command_t::getHash()),
  };
  for (std::int64_t k : kHashes) {
    if (k == hash) return true;
  }
  return false;
}

}  // namespace

std::uint64_t wireBytes(const std::string& channel, std::size_t payload_bytes) {
  const std::uint64_t udp_payload = 8 + channel.size() + 1 + payload_bytes;
  const std::uint64_t ip_payload = udp_payload + 8;
  const std::uint64_t fragments = (ip_payload + 1479) / 1480;
  return ip_payload + 20 * fragments;
}

daemon::MapMirrorOptions TeamMonitorOptions::viewMirrorOptions() {
  daemon::MapMirrorOptions o;
  o.max_request_tiles = deltamap::tile_request_t::MAX_TILES;
  o.request_interval_s = 0.25;
  return o;
}

Status TeamMonitorOptions::validate() const {
  if (sim_prefix.empty()) return core::invalidArgument("sim prefix is empty");
  if (!(error_period_s > 0.0 && error_period_s <= 3600.0)) {
    return core::invalidArgument("error period must be in (0, 3600] s");
  }
  if (!(acceptance_period_s > 0.0 && acceptance_period_s <= 36000.0)) {
    return core::invalidArgument("acceptance period must be in (0, 36000] s");
  }
  if (!(trace_step_m >= 0.0 && trace_step_m <= 100.0)) {
    return core::invalidArgument("trace step must be in [0, 100] m");
  }
  if (!(tile_highlight_s >= 0.0 && tile_highlight_s <= 3600.0)) {
    return core::invalidArgument("tile highlight must be in [0, 3600] s");
  }
  if (!(forgetting_time_s > 0.0 && forgetting_time_s <= 1e7)) {
    return core::invalidArgument("forgetting time must be in (0, 1e7] s");
  }
  return mirror.validate();
}

std::int64_t MonitoredRobot::counter(const std::string& name) const {
  for (const auto& [key, value] : counters) {
    if (key == name) return value;
    if (key.size() > name.size() && key[key.size() - name.size() - 1] == '.' &&
        key.compare(key.size() - name.size(), name.size(), name) == 0) {
      return value;
    }
  }
  return -1;
}

// ---------------------------------------------------------------------------------------------
core::Result<std::unique_ptr<TeamMonitor>> TeamMonitor::create(const TeamMonitorOptions& options) {
  if (Status s = options.validate(); !s) return s;
  auto mirror = daemon::MapMirror::create(options.mirror);
  if (!mirror) return mirror.status();
  return std::unique_ptr<TeamMonitor>(new TeamMonitor(options, std::move(*mirror)));
}

TeamMonitor::TeamMonitor(const TeamMonitorOptions& options,
                         std::unique_ptr<daemon::MapMirror> mirror)
    : options_(options),
      mirror_(std::move(mirror)),
      truth_tiles_channel_(sim::simTruthTilesChannel(options.sim_prefix)),
      truth_pose_prefix_(options.sim_prefix + "_R"),
      clock_channel_(hal::simClockChannel(options.sim_prefix)) {
  hal::reserveMessage(&tiles_msg_);
  hal::reserveMessage(&status_msg_);
}

TeamMonitor::~TeamMonitor() = default;

MonitoredRobot& TeamMonitor::robot(int id) {
  MonitoredRobot& r = robots_[id];
  r.id = id;
  return r;
}

core::TimestampUs TeamMonitor::monitorClockUs() const { return wall_now_us_; }

double TeamMonitor::teamTimeS() const {
  if (has_clock_) return core::usToSeconds(sim_time_us_);
  return has_wall_start_ ? core::usToSeconds(wall_now_us_ - wall_start_us_) : 0.0;
}

void TeamMonitor::onMessage(const std::string& channel, const std::uint8_t* data, std::size_t size,
                            core::TimestampUs wall_us) {
  wall_now_us_ = wall_us;
  if (!has_wall_start_) {
    has_wall_start_ = true;
    wall_start_us_ = wall_us;
  }
  const int sender = senderOf(data, size);
  Traffic& t = traffic_[{channel, sender}];
  // LCM_SELF_TEST: each LCM UDP provider's start-up check (LCM's, not ours).
  if (!isDeltamapType(data, size) && channel != "LCM_SELF_TEST") ++t.foreign_type;
  ++t.messages;
  t.payload_bytes += size;
  t.wire_bytes += wireBytes(channel, size);

  daemon::ExchangeChannel exchange_channel;
  if (daemon::exchangeChannelFromName(channel.c_str(), &exchange_channel)) {
    mirror_->onMessage(channel.c_str(), data, size, monitorClockUs());
    if (exchange_channel == daemon::ExchangeChannel::kTiles) {
      if (!hal::checkedDecode(data, size, &tiles_msg_).isOk()) {
        ++refused_[channel];
        return;
      }
      MonitoredRobot& r = robot(tiles_msg_.header.sender_id);
      const double now_s = teamTimeS();
      const int tiles_x = hal::tilesAlong(tiles_msg_.geometry.width_cells);
      const std::size_t tiles =
          static_cast<std::size_t>(tiles_x) * hal::tilesAlong(tiles_msg_.geometry.height_cells);
      if (r.tile_arrival_s.size() != tiles) r.tile_arrival_s.assign(tiles, -1.0);
      for (int i = 0; i < tiles_msg_.tile_count; ++i) {
        r.arrivals.push_back({now_s, tiles_msg_.tile_x[i], tiles_msg_.tile_y[i],
                              tiles_msg_.width_cells[i], tiles_msg_.height_cells[i]});
        r.tile_arrival_s[static_cast<std::size_t>(tiles_msg_.tile_y[i]) * tiles_x +
                         tiles_msg_.tile_x[i]] = now_s;
      }
      while (r.arrivals.size() > 4096) r.arrivals.pop_front();
    }
    return;
  }
  if (channel == clock_channel_) {
    if (!hal::checkedDecode(data, size, &clock_msg_).isOk()) {
      ++refused_[channel];
      return;
    }
    has_clock_ = true;
    sim_time_us_ = clock_msg_.sim_time_us;
    real_time_factor_ = clock_msg_.real_time_factor;
    return;
  }
  if (channel == truth_tiles_channel_) {
    if (!sim::checkedDecodeTruthTiles(data, size, &tiles_msg_, &scratch_).isOk() ||
        !truth_.apply(tiles_msg_).isOk()) {
      ++refused_[channel];
    }
    if (!has_initial_truth_ && truth_.tilesReceived() == truth_.tileCount()) {
      has_initial_truth_ = true;
      initial_truth_ = truth_.grid();
    }
    return;
  }
  int id = -1;
  std::string suffix;
  const bool robot_channel = parseRobotChannel(channel, "DELTAMAP_R", &id, &suffix);
  const bool truth_channel = !robot_channel &&
                             parseRobotChannel(channel, truth_pose_prefix_, &id, &suffix) &&
                             suffix == sim::kSimTruthPose;
  if ((robot_channel && suffix == hal::kRobotPose) || truth_channel) {
    if (!hal::checkedDecode(data, size, &pose_msg_).isOk() || pose_msg_.header.sender_id != id) {
      ++refused_[channel];
      return;
    }
    onPose(&robot(id), pose_msg_, truth_channel);
    return;
  }
  if (robot_channel && suffix == hal::kRobotStatus) {
    if (!hal::checkedDecode(data, size, &status_msg_).isOk() ||
        status_msg_.header.sender_id != id) {
      ++refused_[channel];
      return;
    }
    MonitoredRobot& r = robot(id);
    r.has_status = true;
    r.mode = status_msg_.mode;
    r.change_score = status_msg_.change_score;
    r.scans_stored = status_msg_.scans_stored;
    r.counters.clear();
    for (int i = 0; i < status_msg_.counter_count; ++i) {
      r.counters.emplace_back(status_msg_.counter_name[i], status_msg_.counter_value[i]);
    }
  }
}

void TeamMonitor::onPose(MonitoredRobot* r, const deltamap::pose_t& pose, bool truth) {
  PoseSample s;
  s.t_s = teamTimeS();
  s.stamp_us = pose.header.stamp_us;
  s.x_m = pose.x_m;
  s.y_m = pose.y_m;
  s.theta_rad = pose.theta_rad;
  s.tracking_state = pose.tracking_state;
  s.match_quality = pose.match_quality;
  if (truth) {
    r->has_truth = true;
    r->truth = s;
    appendTrace(&r->truth_trace, s.x_m, s.y_m, options_.trace_step_m);
    r->unpaired_truths.push_back(s);
    if (r->unpaired_truths.size() > kMaxUnpaired) r->unpaired_truths.pop_front();
  } else {
    r->has_pose = true;
    r->pose = s;
    appendTrace(&r->trace, s.x_m, s.y_m, options_.trace_step_m);
    r->unpaired_poses.push_back(s);
    if (r->unpaired_poses.size() > kMaxUnpaired) r->unpaired_poses.pop_front();
  }
  pair(r);
}

void TeamMonitor::pair(MonitoredRobot* r) {
  // Eq. 4: the estimate and the truth of the same scan (equal stamps on the robot's clock).
  for (auto p = r->unpaired_poses.begin(); p != r->unpaired_poses.end();) {
    auto t = std::find_if(r->unpaired_truths.begin(), r->unpaired_truths.end(),
                          [&](const PoseSample& q) { return q.stamp_us == p->stamp_us; });
    if (t == r->unpaired_truths.end()) {
      ++p;
      continue;
    }
    ErrorSample e;
    e.t_s = std::max(p->t_s, t->t_s);
    e.stamp_us = p->stamp_us;
    e.error_m = std::hypot(t->x_m - p->x_m, t->y_m - p->y_m);
    e.tracking_state = p->tracking_state;
    r->errors.push_back(e);
    r->unpaired_truths.erase(t);
    p = r->unpaired_poses.erase(p);
  }
}

void TeamMonitor::poll(core::TimestampUs wall_us) {
  wall_now_us_ = wall_us;
  if (!has_wall_start_) {
    has_wall_start_ = true;
    wall_start_us_ = wall_us;
  }
  const double now_s = teamTimeS();
  if (truth_.hasGeometry() && now_s >= next_acceptance_s_) {
    sampleAcceptance();
    while (next_acceptance_s_ <= now_s) next_acceptance_s_ += options_.acceptance_period_s;
  }
  for (auto& [id, r] : robots_) {
    while (!r.arrivals.empty() && r.arrivals.front().t_s < now_s - options_.tile_highlight_s) {
      r.arrivals.pop_front();
    }
  }
  mirror_->poll(wall_us);
}

bool TeamMonitor::pop(daemon::OutgoingMessage* message) { return mirror_->pop(message); }

bool TeamMonitor::robotMap(int id, core::TriStateGrid* out) const {
  const daemon::MirroredMap* m = mirror_->findSender(id);
  if (m == nullptr || m->cells.empty()) return false;
  out->geometry = m->geometry;
  out->cells.resize(m->cells.size());
  for (std::size_t i = 0; i < m->cells.size(); ++i) {
    out->cells[i] = static_cast<std::uint8_t>(stateOfCode(m->cells[i]));
  }
  return true;
}

void TeamMonitor::sampleAcceptance() {
  if (!truth_.hasGeometry()) return;
  const double now_s = teamTimeS();
  if (has_initial_truth_ && initial_truth_.geometry.sameAs(truth_.grid().geometry)) {
    if (auto a = core::acceptanceIndex(initial_truth_, truth_.grid())) {
      m0_acceptance_.push_back({now_s, a->index(), a->agree, a->disagree, 0, 0});
    }
  }
  core::TriStateGrid map;
  for (auto& [id, r] : robots_) {
    const daemon::MirroredMap* m = mirror_->findSender(id);
    // A partly mirrored map would score its missing tiles as unknown: only whole maps count.
    if (m == nullptr || m->tilesReceived() < m->tiles_x * m->tiles_y) continue;
    if (!robotMap(id, &map) || !map.geometry.sameAs(truth_.grid().geometry)) continue;
    auto a = core::acceptanceIndex(map, truth_.grid());
    if (!a) continue;
    AcceptanceSample s;
    s.t_s = now_s;
    s.index = a->index();
    s.agree = a->agree;
    s.disagree = a->disagree;
    s.tiles_mirrored = m->tilesReceived();
    s.tiles_total = m->tiles_x * m->tiles_y;
    r.acceptance.push_back(s);
  }
}

std::vector<TeamMonitor::ErrorBin> TeamMonitor::errorBins() const {
  std::vector<ErrorBin> bins;
  double t_min = 1e300, t_max = -1e300;
  for (const auto& [id, r] : robots_) {
    for (const ErrorSample& e : r.errors) {
      t_min = std::min(t_min, e.t_s);
      t_max = std::max(t_max, e.t_s);
    }
  }
  if (t_min > t_max) return bins;
  const double period = options_.error_period_s;
  const long first = static_cast<long>(std::floor(t_min / period));
  const long last = static_cast<long>(std::floor(t_max / period));
  const std::size_t n_bins = static_cast<std::size_t>(last - first + 1);
  const std::size_t n_robots = robots_.size();
  std::vector<double> sum(n_bins * n_robots, 0.0);
  std::vector<int> count(n_bins * n_robots, 0);
  std::size_t k = 0;
  for (const auto& [id, r] : robots_) {
    for (const ErrorSample& e : r.errors) {
      const std::size_t b = static_cast<std::size_t>(std::floor(e.t_s / period) - first);
      sum[b * n_robots + k] += e.error_m;
      ++count[b * n_robots + k];
    }
    ++k;
  }
  for (std::size_t b = 0; b < n_bins; ++b) {
    ErrorBin bin;
    bin.t_s = (first + static_cast<long>(b)) * period;
    double team = 0.0;
    int robots_with_samples = 0;
    for (std::size_t j = 0; j < n_robots; ++j) {
      const int c = count[b * n_robots + j];
      const double mean = c > 0 ? sum[b * n_robots + j] / c : std::nan("");
      bin.robot_mean_m.push_back(mean);
      if (c > 0) {
        team += mean;
        ++robots_with_samples;
      }
    }
    if (robots_with_samples == 0) continue;
    bin.team_mean_m = team / robots_with_samples;  // eq. 5 with r = 1 run
    bins.push_back(std::move(bin));
  }
  return bins;
}

bool TeamMonitor::wholeMapBytes(int id, std::uint64_t* raw_bytes,
                                std::uint64_t* compressed_bytes) const {
  const daemon::MirroredMap* m = mirror_->findSender(id);
  if (m == nullptr || m->cells.empty()) return false;
  hal::TileCodec codec;
  hal::TileBatchBuilder builder;
  std::vector<std::uint8_t> raw(hal::kMaxRawTileBytes);
  deltamap::header_t header{};
  header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  const deltamap::map_geometry_t geometry = hal::toWireGeometry(m->geometry);
  std::uint64_t raw_total = 0, compressed = 0;
  builder.reset(header, geometry);
  for (int ty = 0; ty < m->tiles_y; ++ty) {
    for (int tx = 0; tx < m->tiles_x; ++tx) {
      const core::CellWindow w = hal::tileWindow(m->geometry, tx, ty);
      const int cells = w.width() * w.height();
      const int code_bytes = (cells + 3) / 4;
      std::fill(raw.begin(), raw.begin() + code_bytes, 0);
      int k = 0;
      for (int cy = w.y0; cy < w.y1; ++cy) {
        for (int cx = w.x0; cx < w.x1; ++cx, ++k) {
          const std::int64_t i = m->geometry.linear({cx, cy});
          raw[static_cast<std::size_t>(k / 4)] |=
              static_cast<std::uint8_t>((m->cells[i] & 3) << (2 * (k % 4)));
          raw[static_cast<std::size_t>(code_bytes + k)] = m->time_values[i];
        }
      }
      // Raw: one full tile per batch (two never fit in 1400 bytes).
      raw_total +=
          hal::kTileBatchFixedBytes + hal::kTileBatchPerTileBytes + hal::rawTileBytes(cells);
      hal::TileEntry entry;
      codec.encodeRaw(raw.data(), cells, &entry);
      entry.tile_x = tx;
      entry.tile_y = ty;
      entry.width_cells = w.width();
      entry.height_cells = w.height();
      if (!builder.add(entry)) {
        compressed += static_cast<std::uint64_t>(builder.encodedSize());
        builder.reset(header, geometry);
        builder.add(entry);
      }
    }
  }
  if (!builder.empty()) compressed += static_cast<std::uint64_t>(builder.encodedSize());
  *raw_bytes = raw_total;
  *compressed_bytes = compressed;
  return true;
}

// ---------------------------------------------------------------------------------------------
Status TeamMonitor::writeMetrics(const std::string& dir) const {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return ioError("cannot create " + dir + ": " + ec.message());
  auto open = [&](const std::string& name, std::FILE** f) -> Status {
    *f = std::fopen((dir + "/" + name).c_str(), "wb");
    return *f != nullptr ? Status::ok() : ioError("cannot open " + dir + "/" + name);
  };
  auto close = [&](const std::string& name, std::FILE* f) -> Status {
    const bool ok = std::ferror(f) == 0;
    return std::fclose(f) == 0 && ok ? Status::ok() : ioError("cannot write " + dir + "/" + name);
  };
  std::FILE* f = nullptr;
  // Eq. 4, per scan.
  if (Status s = open("localization_error.csv", &f); !s) return s;
  std::fprintf(f, "t_s,robot,stamp_us,error_m,tracking_state\n");
  for (const auto& [id, r] : robots_) {
    for (const ErrorSample& e : r.errors) {
      std::fprintf(f, "%.3f,%d,%lld,%.4f,%d\n", e.t_s, id, static_cast<long long>(e.stamp_us),
                   e.error_m, e.tracking_state);
    }
  }
  if (Status s = close("localization_error.csv", f); !s) return s;
  // Eq. 5, per bin.
  const std::vector<ErrorBin> bins = errorBins();
  if (Status s = open("localization_error_mean.csv", &f); !s) return s;
  std::fprintf(f, "t_s");
  for (const auto& [id, r] : robots_) std::fprintf(f, ",%s_error_m", robotName(id).c_str());
  std::fprintf(f, ",team_mean_error_m\n");
  for (const ErrorBin& b : bins) {
    std::fprintf(f, "%.3f", b.t_s);
    for (double v : b.robot_mean_m) {
      if (std::isnan(v)) {
        std::fprintf(f, ",");
      } else {
        std::fprintf(f, ",%.4f", v);
      }
    }
    std::fprintf(f, ",%.4f\n", b.team_mean_m);
  }
  if (Status s = close("localization_error_mean.csv", f); !s) return s;
  // Acceptance index.
  if (Status s = open("acceptance_index.csv", &f); !s) return s;
  std::fprintf(f, "t_s,robot,acceptance_index,agree,disagree,tiles_mirrored,tiles_total\n");
  for (const auto& [id, r] : robots_) {
    for (const AcceptanceSample& a : r.acceptance) {
      std::fprintf(f, "%.3f,%d,%.5f,%lld,%lld,%d,%d\n", a.t_s, id, a.index,
                   static_cast<long long>(a.agree), static_cast<long long>(a.disagree),
                   a.tiles_mirrored, a.tiles_total);
    }
  }
  if (Status s = close("acceptance_index.csv", f); !s) return s;
  if (Status s = open("acceptance_initial_truth.csv", &f); !s) return s;
  std::fprintf(f, "t_s,acceptance_index,agree,disagree\n");
  for (const AcceptanceSample& a : m0_acceptance_) {
    std::fprintf(f, "%.3f,%.5f,%lld,%lld\n", a.t_s, a.index, static_cast<long long>(a.agree),
                 static_cast<long long>(a.disagree));
  }
  if (Status s = close("acceptance_initial_truth.csv", f); !s) return s;
  // Traffic.
  if (Status s = open("bytes.csv", &f); !s) return s;
  std::fprintf(f, "channel,sender,messages,payload_bytes,wire_bytes,foreign_type\n");
  for (const auto& [key, t] : traffic_) {
    std::fprintf(f, "%s,%d,%llu,%llu,%llu,%llu\n", key.first.c_str(), key.second,
                 static_cast<unsigned long long>(t.messages),
                 static_cast<unsigned long long>(t.payload_bytes),
                 static_cast<unsigned long long>(t.wire_bytes),
                 static_cast<unsigned long long>(t.foreign_type));
  }
  if (Status s = close("bytes.csv", f); !s) return s;
  // Bytes per dispatch against the whole map + time-map.
  if (Status s = open("dispatch.csv", &f); !s) return s;
  std::fprintf(f,
               "robot,dispatches,dispatch_bytes,bytes_per_dispatch,whole_map_raw_bytes,"
               "whole_map_compressed_bytes,per_dispatch_vs_raw,per_dispatch_vs_compressed\n");
  for (const auto& [id, r] : robots_) {
    const std::int64_t dispatches = r.counter("dispatches");
    const std::int64_t bytes = r.counter("dispatch_bytes");
    std::uint64_t raw = 0, compressed = 0;
    if (dispatches < 0 || bytes < 0 || !wholeMapBytes(id, &raw, &compressed)) continue;
    const double per = dispatches > 0 ? static_cast<double>(bytes) / dispatches : 0.0;
    std::fprintf(f, "%d,%lld,%lld,%.1f,%llu,%llu,%.5f,%.5f\n", id,
                 static_cast<long long>(dispatches), static_cast<long long>(bytes), per,
                 static_cast<unsigned long long>(raw), static_cast<unsigned long long>(compressed),
                 raw > 0 ? per / raw : 0.0, compressed > 0 ? per / compressed : 0.0);
  }
  if (Status s = close("dispatch.csv", f); !s) return s;
  // Plots.
  std::vector<PlotSeries> error_series, acceptance_series;
  int k = 0;
  for (const auto& [id, r] : robots_) {
    PlotSeries e{robotName(id), robotColour(k), {}, 1};
    std::size_t j = static_cast<std::size_t>(k);
    for (const ErrorBin& b : bins) e.points.emplace_back(b.t_s, b.robot_mean_m[j]);
    error_series.push_back(std::move(e));
    // Thinner for each further robot, so maps that agree (overlapping lines) stay visible.
    PlotSeries a{robotName(id), robotColour(k), {}, std::max(1, 2 * (3 - k))};
    for (const AcceptanceSample& s : r.acceptance) a.points.emplace_back(s.t_s, s.index);
    acceptance_series.push_back(std::move(a));
    ++k;
  }
  PlotSeries m0{"initial map", cv::Scalar(150, 150, 150), {}, 1};
  for (const AcceptanceSample& s : m0_acceptance_) m0.points.emplace_back(s.t_s, s.index);
  acceptance_series.push_back(std::move(m0));
  PlotSeries team{"team (eq. 5)", cv::Scalar(0, 0, 0), {}, 2};
  for (const ErrorBin& b : bins) team.points.emplace_back(b.t_s, b.team_mean_m);
  error_series.push_back(std::move(team));
  PlotOptions eo;
  eo.title = "localisation error (eq. 4 per robot, eq. 5 team mean), " +
             std::to_string(static_cast<int>(options_.error_period_s)) + " s bins";
  eo.y_label = "m";
  eo.y_from_zero = true;
  if (Status s = writePng(dir + "/localization_error.png", drawLinePlot(error_series, eo)); !s) {
    return s;
  }
  PlotOptions ao;
  ao.title =
      "acceptance index vs the ground truth (Birk & Carpin): each robot's map, and the "
      "initial map never updated";
  if (Status s = writePng(dir + "/acceptance_index.png", drawLinePlot(acceptance_series, ao)); !s) {
    return s;
  }
  return Status::ok();
}

std::vector<std::string> TeamMonitor::summary() const {
  std::vector<std::string> lines;
  char line[512];
  for (const auto& [id, r] : robots_) {
    double sum = 0.0, max = 0.0;
    for (const ErrorSample& e : r.errors) {
      sum += e.error_m;
      max = std::max(max, e.error_m);
    }
    std::uint64_t tx_bytes = 0, tx_messages = 0;
    for (const auto& [key, t] : traffic_) {
      daemon::ExchangeChannel ch;
      if (key.second == id && daemon::exchangeChannelFromName(key.first.c_str(), &ch)) {
        tx_bytes += t.payload_bytes;
        tx_messages += t.messages;
      }
    }
    std::string acceptance = "no acceptance sample";
    if (!r.acceptance.empty()) {
      const AcceptanceSample& a = r.acceptance.back();
      char buf[160];
      std::snprintf(buf, sizeof(buf), "acceptance %.4f at %.0f s (%lld agree, %lld disagree)",
                    a.index, a.t_s, static_cast<long long>(a.agree),
                    static_cast<long long>(a.disagree));
      acceptance = buf;
    }
    std::snprintf(line, sizeof(line),
                  "%s: error mean %.3f m, max %.3f m over %zu scans; %s; sent %llu exchange "
                  "messages, %llu bytes; %s",
                  robotName(id).c_str(), r.errors.empty() ? 0.0 : sum / r.errors.size(), max,
                  r.errors.size(), acceptance.c_str(), static_cast<unsigned long long>(tx_messages),
                  static_cast<unsigned long long>(tx_bytes),
                  r.has_status ? modeName(r.mode) : "no status");
    lines.emplace_back(line);
    const std::int64_t dispatches = r.counter("dispatches");
    const std::int64_t bytes = r.counter("dispatch_bytes");
    std::uint64_t raw = 0, compressed = 0;
    if (dispatches > 0 && bytes >= 0 && wholeMapBytes(id, &raw, &compressed)) {
      const double per = static_cast<double>(bytes) / dispatches;
      std::snprintf(line, sizeof(line),
                    "%s: %lld dispatches, %.0f bytes each = %.2f %% of the whole map + time-map "
                    "(%llu bytes raw), %.2f %% of it compressed (%llu bytes)",
                    robotName(id).c_str(), static_cast<long long>(dispatches), per,
                    100.0 * per / static_cast<double>(raw), static_cast<unsigned long long>(raw),
                    100.0 * per / static_cast<double>(compressed),
                    static_cast<unsigned long long>(compressed));
      lines.emplace_back(line);
    }
  }
  const std::vector<ErrorBin> bins = errorBins();
  if (!bins.empty()) {
    double sum = 0.0;
    for (const ErrorBin& b : bins) sum += b.team_mean_m;
    std::snprintf(line, sizeof(line),
                  "team: mean localisation error (eq. 5) %.3f m over %zu bins of %.0f s, last "
                  "%.3f m",
                  sum / bins.size(), bins.size(), options_.error_period_s, bins.back().team_mean_m);
    lines.emplace_back(line);
  }
  std::uint64_t refused = 0;
  for (const auto& [channel, n] : refused_) refused += n;
  std::map<std::string, std::uint64_t> channels;
  std::uint64_t foreign = 0;
  for (const auto& [key, t] : traffic_) {
    channels[key.first] += t.messages;
    foreign += t.foreign_type;
  }
  std::snprintf(line, sizeof(line),
                "monitor: %zu channels heard, %llu messages of a type outside lcmtypes/ "
                "(lcm-spy decodes all the others)",
                channels.size(), static_cast<unsigned long long>(foreign));
  lines.emplace_back(line);
  std::snprintf(line, sizeof(line), "monitor: truth tiles %d/%d, %llu messages refused",
                truth_.tilesReceived(), truth_.tileCount(),
                static_cast<unsigned long long>(refused));
  lines.emplace_back(line);
  return lines;
}

// ---------------------------------------------------------------------------------------------
namespace {

// Cells of a tri-state grid as a BGR picture (row 0 = top = max y), disagreement with the
// truth (both known, different) in red.
cv::Mat cellImage(const core::TriStateGrid& grid, const core::TriStateGrid* truth) {
  const core::GridGeometry& g = grid.geometry;
  cv::Mat img(g.height(), g.width(), CV_8UC3);
  const bool compare = truth != nullptr && truth->geometry.sameAs(g);
  for (int cy = 0; cy < g.height(); ++cy) {
    auto* row = img.ptr<cv::Vec3b>(g.height() - 1 - cy);
    for (int cx = 0; cx < g.width(); ++cx) {
      const std::int64_t i = g.linear({cx, cy});
      const auto s = static_cast<core::CellState>(grid.cells[i]);
      cv::Vec3b c = s == core::CellState::kFree       ? cv::Vec3b(254, 254, 254)
                    : s == core::CellState::kOccupied ? cv::Vec3b(0, 0, 0)
                                                      : cv::Vec3b(205, 205, 205);
      if (compare && s != core::CellState::kUnknown) {
        const auto t = static_cast<core::CellState>(truth->cells[i]);
        if (t != core::CellState::kUnknown && t != s) {
          c = s == core::CellState::kOccupied ? cv::Vec3b(30, 30, 200) : cv::Vec3b(120, 120, 255);
        }
      }
      row[cx] = c;
    }
  }
  return img;
}

// The paper's Fig. 3 colours: black = just seen (T = 1), white = forgotten (T = 0). Each tile's
// values as sent, decayed by eq. 3 (exp(-age / C_t) for small steps) since the tile arrived.
cv::Mat timeImage(const daemon::MirroredMap& m, const std::vector<double>& arrival_s, double now_s,
                  double forgetting_time_s) {
  const core::GridGeometry& g = m.geometry;
  cv::Mat img(g.height(), g.width(), CV_8UC3);
  const bool aged = arrival_s.size() == static_cast<std::size_t>(m.tiles_x) * m.tiles_y;
  for (int cy = 0; cy < g.height(); ++cy) {
    auto* row = img.ptr<cv::Vec3b>(g.height() - 1 - cy);
    for (int cx = 0; cx < g.width(); ++cx) {
      double factor = 1.0;
      if (aged) {
        const double t = arrival_s[static_cast<std::size_t>(cy / 32) * m.tiles_x + cx / 32];
        if (t >= 0.0 && now_s > t) factor = std::exp(-(now_s - t) / forgetting_time_s);
      }
      const double value = m.time_values[g.linear({cx, cy})] * factor;
      const auto v = static_cast<std::uint8_t>(255 - std::lround(value));
      row[cx] = cv::Vec3b(v, v, v);
    }
  }
  return img;
}

struct PanelFrame {
  const core::GridGeometry* geometry;
  double scale;  // pixels per cell
  int height_px;
  cv::Point toPixel(double x_m, double y_m) const {
    double gx = 0.0, gy = 0.0;
    geometry->worldToGrid(x_m, y_m, &gx, &gy);
    return cv::Point(static_cast<int>(std::lround(gx * scale)),
                     static_cast<int>(std::lround(height_px - gy * scale)));
  }
};

cv::Mat scaled(const cv::Mat& cells, double scale) {
  cv::Mat out;
  const int w = std::max(1, static_cast<int>(std::lround(cells.cols * scale)));
  const int h = std::max(1, static_cast<int>(std::lround(cells.rows * scale)));
  cv::resize(cells, out, cv::Size(w, h), 0, 0, scale < 1.0 ? cv::INTER_AREA : cv::INTER_NEAREST);
  return out;
}

void drawPose(cv::Mat* img, const PanelFrame& f, const PoseSample& p, const cv::Scalar& c,
              bool filled) {
  const cv::Point at = f.toPixel(p.x_m, p.y_m);
  const double len_m = 0.8;
  const cv::Point tip =
      f.toPixel(p.x_m + len_m * std::cos(p.theta_rad), p.y_m + len_m * std::sin(p.theta_rad));
  cv::circle(*img, at, 5, c, filled ? cv::FILLED : 2, cv::LINE_AA);
  cv::line(*img, at, tip, c, 2, cv::LINE_AA);
}

void drawTrace(cv::Mat* img, const PanelFrame& f, const std::vector<cv::Point2d>& trace,
               const cv::Scalar& c, int thickness) {
  if (trace.size() < 2) return;
  std::vector<cv::Point> pts;
  pts.reserve(trace.size());
  for (const cv::Point2d& p : trace) pts.push_back(f.toPixel(p.x, p.y));
  cv::polylines(*img, pts, false, c, thickness, cv::LINE_AA);
}

cv::Mat titled(const cv::Mat& panel, const std::vector<std::string>& lines,
               const cv::Scalar& colour) {
  const int header = 8 + 18 * static_cast<int>(lines.size());
  cv::Mat out(panel.rows + header, panel.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  for (std::size_t k = 0; k < lines.size(); ++k) {
    cv::putText(out, lines[k], cv::Point(4, 18 + 18 * static_cast<int>(k)),
                cv::FONT_HERSHEY_SIMPLEX, 0.45, k == 0 ? colour : cv::Scalar(40, 40, 40), 1,
                cv::LINE_AA);
  }
  panel.copyTo(out(cv::Rect(0, header, panel.cols, panel.rows)));
  return out;
}

}  // namespace

cv::Mat TeamMonitor::render(int panel_px) const {
  std::vector<cv::Mat> columns;
  const core::TriStateGrid* truth = truth_.hasGeometry() ? &truth_.grid() : nullptr;
  const double now_s = teamTimeS();
  char buf[256];
  int k = 0;
  core::TriStateGrid map;
  for (const auto& [id, r] : robots_) {
    const cv::Scalar colour = robotColour(k++);
    std::vector<std::string> lines;
    std::snprintf(buf, sizeof(buf), "%s  %s  Q %.2f  stored %d", robotName(id).c_str(),
                  r.has_status ? modeName(r.mode) : "-", r.change_score, r.scans_stored);
    lines.emplace_back(buf);
    char error[32] = "-", acceptance[32] = "-";
    if (!r.errors.empty()) std::snprintf(error, sizeof(error), "%.3f m", r.errors.back().error_m);
    if (!r.acceptance.empty()) {
      std::snprintf(acceptance, sizeof(acceptance), "%.4f", r.acceptance.back().index);
    }
    std::snprintf(buf, sizeof(buf), "error %s  acceptance %s", error, acceptance);
    lines.emplace_back(buf);
    const daemon::MirroredMap* m = mirror_->findSender(id);
    cv::Mat column;
    if (m == nullptr || m->cells.empty() || !robotMap(id, &map)) {
      lines.emplace_back("no map tiles yet");
      cv::Mat empty(panel_px, panel_px, CV_8UC3, cv::Scalar(205, 205, 205));
      column = titled(empty, lines, colour);
    } else {
      std::snprintf(
          buf, sizeof(buf), "tiles %d/%d  %s", m->tilesReceived(), m->tiles_x * m->tiles_y,
          m->tracking_state == deltamap::map_tiles_t::TRACKING_OK ? "tracking" : "not tracking");
      lines.emplace_back(buf);
      const double scale = static_cast<double>(panel_px) / m->geometry.width();
      cv::Mat map_img = scaled(cellImage(map, truth), scale);
      const PanelFrame f{&m->geometry, scale, map_img.rows};
      for (const TileArrival& a : r.arrivals) {
        const double age = options_.tile_highlight_s > 0.0
                               ? std::clamp((now_s - a.t_s) / options_.tile_highlight_s, 0.0, 1.0)
                               : 1.0;
        const cv::Scalar c(0, 140 + 100 * age, 255);
        const int x0 = static_cast<int>(std::lround(a.tile_x * 32 * scale));
        const int x1 = static_cast<int>(std::lround((a.tile_x * 32 + a.width_cells) * scale));
        const int y1 = map_img.rows - static_cast<int>(std::lround(a.tile_y * 32 * scale));
        const int y0 =
            map_img.rows - static_cast<int>(std::lround((a.tile_y * 32 + a.height_cells) * scale));
        cv::rectangle(map_img, cv::Point(x0, y0), cv::Point(x1 - 1, y1 - 1), c, 2);
      }
      drawTrace(&map_img, f, r.truth_trace, cv::Scalar(90, 180, 90), 1);
      drawTrace(&map_img, f, r.trace, colour, 1);
      if (r.has_truth) drawPose(&map_img, f, r.truth, cv::Scalar(60, 160, 60), false);
      if (r.has_pose) drawPose(&map_img, f, r.pose, colour, true);
      cv::Mat time_img =
          scaled(timeImage(*m, r.tile_arrival_s, now_s, options_.forgetting_time_s), scale);
      cv::putText(time_img, "time-map as sent, decayed since (black: just seen)", cv::Point(4, 14),
                  cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 140, 255), 1, cv::LINE_AA);
      if (r.has_pose) drawPose(&time_img, f, r.pose, colour, true);
      cv::Mat stacked;
      cv::vconcat(map_img, time_img, stacked);
      column = titled(stacked, lines, colour);
    }
    columns.push_back(column);
  }
  // The truth with every robot.
  {
    std::vector<std::string> lines;
    std::snprintf(buf, sizeof(buf), "ground truth  %s", truth ? "" : "(not heard)");
    lines.emplace_back(buf);
    std::snprintf(buf, sizeof(buf), "t %.1f s  %s", now_s, has_clock_ ? "simulated" : "wall");
    lines.emplace_back(buf);
    std::snprintf(buf, sizeof(buf), "tiles %d/%d", truth_.tilesReceived(), truth_.tileCount());
    lines.emplace_back(buf);
    cv::Mat panel;
    if (truth != nullptr) {
      const double scale = static_cast<double>(panel_px) / truth->geometry.width();
      panel = scaled(cellImage(*truth, nullptr), scale);
      const PanelFrame f{&truth->geometry, scale, panel.rows};
      int j = 0;
      for (const auto& [id, r] : robots_) {
        const cv::Scalar colour = robotColour(j++);
        drawTrace(&panel, f, r.truth_trace, colour, 1);
        if (r.has_truth) drawPose(&panel, f, r.truth, colour, true);
        if (r.has_pose) drawPose(&panel, f, r.pose, colour, false);
      }
    } else {
      panel = cv::Mat(panel_px, panel_px, CV_8UC3, cv::Scalar(205, 205, 205));
    }
    columns.push_back(titled(panel, lines, cv::Scalar(40, 40, 40)));
  }
  int height = 0;
  for (const cv::Mat& c : columns) height = std::max(height, c.rows);
  for (cv::Mat& c : columns) {
    if (c.rows < height) {
      cv::Mat padded(height, c.cols, CV_8UC3, cv::Scalar(255, 255, 255));
      c.copyTo(padded(cv::Rect(0, 0, c.cols, c.rows)));
      c = padded;
    }
  }
  cv::Mat frame;
  cv::hconcat(columns, frame);
  return frame;
}

}  // namespace deltamap::tools
