#include "hal/carmen/carmen_log.h"

#include <zlib.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <vector>

namespace deltamap::hal {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Splits on blanks without allocating per token beyond the vector.
class Tokens {
 public:
  explicit Tokens(std::string_view line) {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
      if (j > i) tokens_.push_back(line.substr(i, j - i));
      i = j;
    }
  }
  std::size_t size() const { return tokens_.size(); }
  std::string_view operator[](std::size_t i) const { return tokens_[i]; }

 private:
  std::vector<std::string_view> tokens_;
};

bool parseDouble(std::string_view s, double* out) {
  // std::from_chars for double is available in GCC 11+.
  const char* end = s.data() + s.size();
  auto r = std::from_chars(s.data(), end, *out);
  return r.ec == std::errc() && r.ptr == end && std::isfinite(*out);
}

bool toInt(std::string_view s, int* out) {
  const char* end = s.data() + s.size();
  auto r = std::from_chars(s.data(), end, *out);
  return r.ec == std::errc() && r.ptr == end;
}

core::Status bad(const std::string& what) { return core::invalidArgument(what); }

// Reads count doubles starting at token index first.
bool readDoubles(const Tokens& t, std::size_t first, std::size_t count, double* out) {
  if (first + count > t.size()) return false;
  for (std::size_t k = 0; k < count; ++k) {
    if (!parseDouble(t[first + k], &out[k])) return false;
  }
  return true;
}

void fillScan(const Tokens& t, std::size_t first, int n, double angle_min, double increment,
              const CarmenOptions& options, core::Scan* scan, bool* ok) {
  scan->beam_count = n;
  scan->angle_min_rad = angle_min;
  scan->angle_increment_rad = increment;
  scan->range_min_m = options.range_min_m;
  scan->range_max_m = options.range_max_m;
  *ok = true;
  for (int i = 0; i < n; ++i) {
    double r;
    // Scans hold floats: a reading beyond float range is as unusable as a non-number.
    if (!parseDouble(t[first + static_cast<std::size_t>(i)], &r) ||
        std::fabs(r) > static_cast<double>(std::numeric_limits<float>::max())) {
      *ok = false;
      return;
    }
    scan->ranges_m[static_cast<std::size_t>(i)] = static_cast<float>(r);
    std::uint8_t flag = core::kBeamOk;
    if (r >= options.range_max_m)
      flag = core::kBeamOverflow;
    else if (r < options.range_min_m || r <= 0.0)
      flag = core::kBeamInvalid;
    scan->flags[static_cast<std::size_t>(i)] = flag;
  }
}

}  // namespace

core::Status CarmenOptions::validate() const {
  if (!std::isfinite(range_max_m) || range_max_m <= 0.0) {
    return core::invalidArgument("carmen.range_max_m must be > 0");
  }
  if (!std::isfinite(range_min_m) || range_min_m < 0.0 || range_min_m >= range_max_m) {
    return core::invalidArgument("carmen.range_min_m must be in [0, range_max_m)");
  }
  if (!std::isfinite(max_backwards_step_s) || max_backwards_step_s < 0.0) {
    return core::invalidArgument("carmen.max_backwards_step_s must be >= 0");
  }
  return core::Status::ok();
}

core::Status parseCarmenLine(std::string_view line, const CarmenOptions& options,
                             CarmenRecord* record) {
  const Tokens t(line);
  if (t.size() == 0) return core::Status(core::StatusCode::kNotFound, "empty line");
  const std::string_view kind = t[0];
  if (kind == "FLASER") {
    // FLASER n r1..rn x y theta odom_x odom_y odom_theta timestamp host logger_timestamp
    int n = 0;
    if (t.size() < 2 || !toInt(t[1], &n)) return bad("FLASER: missing reading count");
    if (n <= 0 || n > core::kMaxBeams) {
      return bad("FLASER: reading count " + std::to_string(n) + " outside [1, 401]");
    }
    const std::size_t expected = 2 + static_cast<std::size_t>(n) + 9;
    if (t.size() != expected) {
      return bad("FLASER: expected " + std::to_string(expected) + " fields, got " +
                 std::to_string(t.size()));
    }
    // 180° field: odd counts include both ends (181 = 1°), even counts (and a lone reading,
    // which has no two ends) are π/n apart.
    const double increment = (n % 2 == 1 && n > 1) ? kPi / (n - 1) : kPi / n;
    bool ok = false;
    fillScan(t, 2, n, -kPi / 2.0, increment, options, &record->scan, &ok);
    if (!ok) return bad("FLASER: a range reading is not a finite number");
    double v[7];
    if (!readDoubles(t, 2 + static_cast<std::size_t>(n), 6, v) ||
        !parseDouble(t[8 + static_cast<std::size_t>(n)], &v[6])) {
      return bad("FLASER: pose or timestamp is not a finite number");
    }
    record->kind = CarmenRecord::Kind::kLaser;
    record->laser_pose = {v[0], v[1], core::normalizeAngle(v[2])};
    record->robot_pose = {v[3], v[4], core::normalizeAngle(v[5])};
    record->timestamp_s = v[6];
    record->scan.stamp_us = static_cast<core::TimestampUs>(std::llround(v[6] * 1e6));
    return core::Status::ok();
  }
  if (kind == "ROBOTLASER1") {
    // ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r1..rn
    //   n_rem rem1..rem_nrem lx ly ltheta rx ry rtheta tv rv fsd ssd turn_axis ts host lts
    double head[6];
    if (!readDoubles(t, 2, 6, head)) return bad("ROBOTLASER1: malformed header");
    int n = 0;
    if (t.size() < 9 || !toInt(t[8], &n)) return bad("ROBOTLASER1: missing reading count");
    if (n <= 0 || n > core::kMaxBeams) {
      return bad("ROBOTLASER1: reading count " + std::to_string(n) + " outside [1, 401]");
    }
    const std::size_t rem_at = 9 + static_cast<std::size_t>(n);
    int n_rem = 0;
    if (t.size() <= rem_at || !toInt(t[rem_at], &n_rem) || n_rem < 0 || n_rem > 100000) {
      return bad("ROBOTLASER1: malformed remission count");
    }
    const std::size_t tail = rem_at + 1 + static_cast<std::size_t>(n_rem);
    if (t.size() != tail + 14) {
      return bad("ROBOTLASER1: expected " + std::to_string(tail + 14) + " fields, got " +
                 std::to_string(t.size()));
    }
    CarmenOptions o = options;
    o.range_max_m = std::min(options.range_max_m, head[3] > 0 ? head[3] : options.range_max_m);
    bool ok = false;
    fillScan(t, 9, n, head[0], head[2], o, &record->scan, &ok);
    if (!ok) return bad("ROBOTLASER1: a range reading is not a finite number");
    double v[6];
    double ts;
    if (!readDoubles(t, tail, 6, v) || !parseDouble(t[tail + 11], &ts)) {
      return bad("ROBOTLASER1: pose or timestamp is not a finite number");
    }
    record->kind = CarmenRecord::Kind::kLaser;
    record->laser_pose = {v[0], v[1], core::normalizeAngle(v[2])};
    record->robot_pose = {v[3], v[4], core::normalizeAngle(v[5])};
    record->timestamp_s = ts;
    record->scan.stamp_us = static_cast<core::TimestampUs>(std::llround(ts * 1e6));
    return core::Status::ok();
  }
  if (kind == "ODOM") {
    // ODOM x y theta tv rv accel timestamp host logger_timestamp
    if (t.size() != 10) {
      return bad("ODOM: expected 10 fields, got " + std::to_string(t.size()));
    }
    double v[7];
    if (!readDoubles(t, 1, 7, v)) return bad("ODOM: a field is not a finite number");
    record->kind = CarmenRecord::Kind::kOdometry;
    record->robot_pose = {v[0], v[1], core::normalizeAngle(v[2])};
    record->laser_pose = record->robot_pose;
    record->tv_mps = v[3];
    record->rv_radps = v[4];
    record->timestamp_s = v[6];
    record->scan.beam_count = 0;
    return core::Status::ok();
  }
  return core::Status(core::StatusCode::kNotFound, "not a record we use");
}

std::string formatFlaserLine(const core::Scan& scan, const core::Pose2& laser_pose,
                             const core::Pose2& robot_pose, double timestamp_s) {
  std::ostringstream out;
  out.precision(6);
  out << std::fixed;
  out << "FLASER " << scan.beam_count;
  for (int i = 0; i < scan.beam_count; ++i) {
    // CARMEN has no flags: a beam without a return is written at max range (traced free by
    // readers), an invalid or dazzled one as 0 (read back as invalid, never traced).
    double r = scan.range_max_m;
    if (scan.flags[i] & (core::kBeamInvalid | core::kBeamDazzle))
      r = 0.0;
    else if (scan.hasReturn(i))
      r = scan.ranges_m[i];
    out << ' ' << r;
  }
  out << ' ' << laser_pose.x_m << ' ' << laser_pose.y_m << ' ' << laser_pose.theta_rad << ' '
      << robot_pose.x_m << ' ' << robot_pose.y_m << ' ' << robot_pose.theta_rad << ' '
      << timestamp_s << " deltamap " << timestamp_s;
  return out.str();
}

std::string formatCarmenOdomLine(const core::Pose2& pose, double tv_mps, double rv_radps,
                                 double timestamp_s) {
  std::ostringstream out;
  out.precision(6);
  out << std::fixed << "ODOM " << pose.x_m << ' ' << pose.y_m << ' ' << pose.theta_rad << ' '
      << tv_mps << ' ' << rv_radps << " 0 " << timestamp_s << " deltamap " << timestamp_s;
  return out.str();
}

core::Result<std::unique_ptr<CarmenLogReader>> CarmenLogReader::open(const std::string& path,
                                                                     const CarmenOptions& options) {
  if (auto s = options.validate(); !s.isOk()) return s;
  gzFile f = gzopen(path.c_str(), "rb");
  if (f == nullptr) {
    return core::Status(core::StatusCode::kNotFound, path + ": cannot open CARMEN log");
  }
  std::unique_ptr<CarmenLogReader> reader(new CarmenLogReader());
  reader->path_ = path;
  reader->options_ = options;
  reader->gz_ = f;
  return reader;
}

CarmenLogReader::~CarmenLogReader() {
  if (gz_ != nullptr) gzclose(static_cast<gzFile>(gz_));
}

bool CarmenLogReader::readLine(std::string* line) {
  line->clear();
  char buf[4096];
  bool any = false;
  while (gzgets(static_cast<gzFile>(gz_), buf, sizeof(buf)) != nullptr) {
    any = true;
    line->append(buf);
    if (!line->empty() && line->back() == '\n') {
      line->pop_back();
      break;
    }
  }
  return any;
}

core::Status CarmenLogReader::next(CarmenRecord* record) {
  std::string line;
  while (readLine(&line)) {
    ++line_number_;
    if (line.size() > 1000000) {
      return core::invalidArgument(path_ + ":" + std::to_string(line_number_) +
                                   ": line longer than 1 MB");
    }
    const core::Status s = parseCarmenLine(line, options_, record);
    if (s.code() == core::StatusCode::kNotFound) continue;
    if (!s.isOk()) {
      return core::invalidArgument(path_ + ":" + std::to_string(line_number_) + ": " + s.message());
    }
    if (record->timestamp_s < last_timestamp_s_) {
      if (last_timestamp_s_ - record->timestamp_s > options_.max_backwards_step_s) {
        ++large_backwards_steps_;
      }
      record->timestamp_s = last_timestamp_s_;
      record->scan.stamp_us = static_cast<core::TimestampUs>(std::llround(last_timestamp_s_ * 1e6));
      ++clamped_timestamps_;
    }
    last_timestamp_s_ = record->timestamp_s;
    return core::Status::ok();
  }
  int err = 0;
  const char* msg = gzerror(static_cast<gzFile>(gz_), &err);
  if (err != Z_OK && err != Z_STREAM_END) {
    return core::Status(core::StatusCode::kIoError, path_ + ": " + (msg ? msg : "read error"));
  }
  return core::Status(core::StatusCode::kNotFound, "end of log");
}

}  // namespace deltamap::hal
