#include "hal/lcm/checked_decode.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace deltamap::hal {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kAngleSlackRad = 1e-6;  // tolerance on angles normalised to [-pi, pi]
constexpr double kMaxCoordinateM = 1e6;  // |x|, |y| of any position in a map frame
constexpr double kMaxResolutionM = 10.0;
constexpr double kMaxRangeM = 1000.0;       // laser range_max_m limit
constexpr double kMaxSpeedMps = 10.0;       // |v| of odometry and commands
constexpr double kMaxTurnRateRadps = 20.0;  // |w| of odometry and commands
constexpr double kMaxBatteryV = 100.0;
constexpr std::int32_t kMaxTileIndex = 2048 * 2048;  // ceil(MAX_SIDE_CELLS / 32)^2

using deltamap::header_t;

std::int16_t readI16(const std::uint8_t* p) {
  return static_cast<std::int16_t>(static_cast<std::uint16_t>(p[0] << 8 | p[1]));
}
std::int32_t readI32(const std::uint8_t* p) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(p[0]) << 24 |
                                   static_cast<std::uint32_t>(p[1]) << 16 |
                                   static_cast<std::uint32_t>(p[2]) << 8 | p[3]);
}
std::int64_t readI64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = v << 8 | p[i];
  return static_cast<std::int64_t>(v);
}

core::Status fail(core::StatusCode code, const char* type, const std::string& what) {
  return core::Status(code, std::string(type) + ": " + what);
}
core::Status invalid(const char* type, const std::string& what) {
  return fail(core::StatusCode::kInvalidArgument, type, what);
}
core::Status tooLarge(const char* type, const std::string& what) {
  return fail(core::StatusCode::kOutOfRange, type, what);
}
core::Status corrupt(const char* type, const std::string& what) {
  return fail(core::StatusCode::kDataLoss, type, what);
}

bool finiteWithin(double v, double limit) { return std::isfinite(v) && std::fabs(v) <= limit; }
bool angleOk(double a) { return std::isfinite(a) && std::fabs(a) <= kPi + kAngleSlackRad; }
bool robotIdOk(std::int32_t id) { return id >= 0 && id <= header_t::MAX_ROBOT_ID; }

// Encoded size (hash included) of a default T: its fixed part, all counts zero.
template <typename T>
int fixedEncodedSize() {
  static const int size = 8 + T()._getEncodedSizeNoHash();
  return size;
}

// Reads the int16 count at offset and checks 0 <= count <= max_count.
core::Status readCount(const std::uint8_t* bytes, std::size_t size, std::size_t offset,
                       int max_count, const char* type, const char* field, int* count) {
  if (offset + 2 > size) return corrupt(type, "truncated before " + std::string(field));
  *count = readI16(bytes + offset);
  if (*count < 0) return corrupt(type, std::string(field) + " negative");
  if (*count > max_count) {
    return tooLarge(type, std::string(field) + " " + std::to_string(*count) + " > " +
                              std::to_string(max_count));
  }
  return core::Status::ok();
}

// Type-specific length checks on the raw bytes (hash already checked).
core::Status precheck(const std::uint8_t*, std::size_t, const void*) { return core::Status::ok(); }

core::Status precheck(const std::uint8_t* bytes, std::size_t size, const deltamap::map_tiles_t*) {
  using T = deltamap::map_tiles_t;
  const char* type = T::getTypeName();
  if (size > static_cast<std::size_t>(T::MAX_ENCODED_BYTES)) {
    return tooLarge(type, std::to_string(size) + " bytes > MAX_ENCODED_BYTES");
  }
  // Bytes per tile across the parallel arrays (tile_x ... payload_size).
  static const int per_tile_bytes = [] {
    T one{};
    one.tile_count = 1;
    one.tile_x.resize(1);
    one.tile_y.resize(1);
    one.width_cells.resize(1);
    one.height_cells.resize(1);
    one.version.resize(1);
    one.raw_crc32.resize(1);
    one.encoding.resize(1);
    one.payload_size.resize(1);
    return one.getEncodedSize() - fixedEncodedSize<T>();
  }();
  const std::size_t tile_count_offset = fixedEncodedSize<T>() - 4;
  int tile_count = 0;
  core::Status s =
      readCount(bytes, size, tile_count_offset, T::MAX_TILES, type, "tile_count", &tile_count);
  if (!s.isOk()) return s;
  int payload_bytes = 0;
  return readCount(bytes, size, tile_count_offset + 2 + tile_count * per_tile_bytes,
                   T::MAX_ENCODED_BYTES, type, "payload_bytes", &payload_bytes);
}

core::Status precheck(const std::uint8_t* bytes, std::size_t size, const deltamap::tile_digest_t*) {
  using T = deltamap::tile_digest_t;
  int count = 0;
  return readCount(bytes, size, fixedEncodedSize<T>() - 2, T::MAX_ENTRIES, T::getTypeName(),
                   "entry_count", &count);
}

core::Status precheck(const std::uint8_t* bytes, std::size_t size,
                      const deltamap::tile_request_t*) {
  using T = deltamap::tile_request_t;
  int count = 0;
  return readCount(bytes, size, fixedEncodedSize<T>() - 2, T::MAX_TILES, T::getTypeName(),
                   "tile_count", &count);
}

core::Status precheck(const std::uint8_t* bytes, std::size_t size, const deltamap::laser_scan_t*) {
  using T = deltamap::laser_scan_t;
  int count = 0;
  return readCount(bytes, size, fixedEncodedSize<T>() - 2, T::MAX_BEAMS, T::getTypeName(),
                   "beam_count", &count);
}

core::Status precheck(const std::uint8_t* bytes, std::size_t size,
                      const deltamap::robot_status_t*) {
  using T = deltamap::robot_status_t;
  const char* type = T::getTypeName();
  int count = 0;
  const std::size_t fixed = fixedEncodedSize<T>();
  core::Status s =
      readCount(bytes, size, fixed - 2, T::MAX_COUNTERS, type, "counter_count", &count);
  if (!s.isOk()) return s;
  // LCM strings: int32 length including the terminating NUL, then the bytes. The generated
  // decoder trusts a length <= 0 (it would ask std::string for ~4 GiB), so check each here.
  std::size_t pos = fixed;
  for (int i = 0; i < count; ++i) {
    if (pos + 4 > size) return corrupt(type, "truncated in counter_name");
    const std::int32_t length = readI32(bytes + pos);
    if (length < 1) return corrupt(type, "counter_name length < 1");
    if (length > T::MAX_NAME_LENGTH + 1) return tooLarge(type, "counter_name too long");
    pos += 4;
    if (pos + static_cast<std::size_t>(length) > size) {
      return corrupt(type, "truncated in counter_name");
    }
    if (bytes[pos + length - 1] != 0) return corrupt(type, "counter_name not NUL-terminated");
    pos += static_cast<std::size_t>(length);
  }
  return core::Status::ok();
}

// The generated decoder leaves arrays untouched when their count is 0: clear them, so the
// message is consistent (sizes == counts) whatever it held before.
void clearEmptyArrays(void*) {}
void clearEmptyArrays(deltamap::map_tiles_t* m) {
  if (m->tile_count == 0) {
    m->tile_x.clear();
    m->tile_y.clear();
    m->width_cells.clear();
    m->height_cells.clear();
    m->version.clear();
    m->raw_crc32.clear();
    m->encoding.clear();
    m->payload_size.clear();
  }
  if (m->payload_bytes == 0) m->payload.clear();
}
void clearEmptyArrays(deltamap::tile_digest_t* m) {
  if (m->entry_count == 0) m->versions.clear();
}
void clearEmptyArrays(deltamap::tile_request_t* m) {
  if (m->tile_count == 0) m->tile_index.clear();
}
void clearEmptyArrays(deltamap::laser_scan_t* m) {
  if (m->beam_count == 0) {
    m->ranges_m.clear();
    m->flags.clear();
  }
}
void clearEmptyArrays(deltamap::robot_status_t* m) {
  if (m->counter_count == 0) {
    m->counter_name.clear();
    m->counter_value.clear();
  }
}

template <typename T>
core::Status decodeChecked(const void* data, std::size_t size, T* msg) {
  const char* type = T::getTypeName();
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  if (bytes == nullptr || size < 8) {
    return corrupt(type, "truncated (" + std::to_string(size) + " bytes)");
  }
  if (size > kMaxEncodedMessageBytes) return tooLarge(type, std::to_string(size) + " bytes");
  if (readI64(bytes) != T::getHash()) return corrupt(type, "wrong type hash");
  core::Status s = precheck(bytes, size, static_cast<const T*>(msg));
  if (!s.isOk()) return s;
  const int decoded = msg->decode(data, 0, static_cast<int>(size));
  if (decoded < 0) return corrupt(type, "truncated or malformed");
  if (static_cast<std::size_t>(decoded) != size) {
    return corrupt(type, std::to_string(size - decoded) + " trailing bytes");
  }
  clearEmptyArrays(msg);
  return validateMessage(*msg);
}

template <typename V>
bool sized(const V& v, int count) {
  return v.size() == static_cast<std::size_t>(count);
}

int tilesAlong(int cells) {
  return (cells + deltamap::map_tiles_t::TILE_SIDE_CELLS - 1) /
         deltamap::map_tiles_t::TILE_SIDE_CELLS;
}

}  // namespace

core::Status validateHeader(const header_t& header, int min_sender_id) {
  if (header.schema_version != header_t::SCHEMA_VERSION) {
    return invalid("header_t", "schema_version " + std::to_string(header.schema_version) +
                                   " != " + std::to_string(header_t::SCHEMA_VERSION));
  }
  if (header.sender_id < min_sender_id || header.sender_id > header_t::MAX_ROBOT_ID) {
    return invalid("header_t", "sender_id " + std::to_string(header.sender_id) + " out of range");
  }
  if (header.seq < 0) return invalid("header_t", "negative seq");
  if (header.stamp_us < 0) return invalid("header_t", "negative stamp_us");
  return core::Status::ok();
}

core::Status validateGeometry(const deltamap::map_geometry_t& g) {
  using G = deltamap::map_geometry_t;
  if (!finiteWithin(g.origin_x_m, kMaxCoordinateM) ||
      !finiteWithin(g.origin_y_m, kMaxCoordinateM)) {
    return invalid("map_geometry_t", "origin not finite or beyond 1e6 m");
  }
  if (!angleOk(g.origin_yaw_rad))
    return invalid("map_geometry_t", "origin_yaw_rad not in [-pi, pi]");
  if (!(g.resolution_m > 0.0 && g.resolution_m <= kMaxResolutionM)) {
    return invalid("map_geometry_t", "resolution_m not in (0, 10]");
  }
  if (g.width_cells < 1 || g.height_cells < 1 || g.width_cells > G::MAX_SIDE_CELLS ||
      g.height_cells > G::MAX_SIDE_CELLS) {
    return tooLarge("map_geometry_t", "size not in 1..MAX_SIDE_CELLS");
  }
  if (static_cast<std::int64_t>(g.width_cells) * g.height_cells > G::MAX_CELLS) {
    return tooLarge("map_geometry_t", "more than MAX_CELLS cells");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::map_tiles_t& m) {
  using T = deltamap::map_tiles_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  s = validateGeometry(m.geometry);
  if (!s.isOk()) return s;
  if (m.tracking_state < T::TRACKING_UNINITIALIZED || m.tracking_state > T::TRACKING_POOR) {
    return invalid(type, "unknown tracking_state");
  }
  if (!(m.match_quality == -1.0f || (m.match_quality >= 0.0f && m.match_quality <= 1.0f))) {
    return invalid(type, "match_quality not in [0, 1] or -1");
  }
  if (m.tile_count < 0 || m.tile_count > T::MAX_TILES) return tooLarge(type, "tile_count");
  const int n = m.tile_count;
  if (!sized(m.tile_x, n) || !sized(m.tile_y, n) || !sized(m.width_cells, n) ||
      !sized(m.height_cells, n) || !sized(m.version, n) || !sized(m.raw_crc32, n) ||
      !sized(m.encoding, n) || !sized(m.payload_size, n)) {
    return invalid(type, "array sizes differ from tile_count");
  }
  if (m.payload_bytes < 0 || !sized(m.payload, m.payload_bytes)) {
    return invalid(type, "payload size differs from payload_bytes");
  }
  const int tiles_x = tilesAlong(m.geometry.width_cells);
  const int tiles_y = tilesAlong(m.geometry.height_cells);
  int payload_sum = 0;
  int payload_offset = 0;
  for (int i = 0; i < n; ++i) {
    // Built only on failure: validating a good batch allocates nothing.
    const auto tile = [i] { return "tile " + std::to_string(i); };
    if (m.tile_x[i] < 0 || m.tile_x[i] >= tiles_x || m.tile_y[i] < 0 || m.tile_y[i] >= tiles_y) {
      return invalid(type, tile() + " outside the map");
    }
    const int width = std::min<int>(T::TILE_SIDE_CELLS,
                                    m.geometry.width_cells - m.tile_x[i] * T::TILE_SIDE_CELLS);
    const int height = std::min<int>(T::TILE_SIDE_CELLS,
                                     m.geometry.height_cells - m.tile_y[i] * T::TILE_SIDE_CELLS);
    if (m.width_cells[i] != width || m.height_cells[i] != height) {
      return invalid(type, tile() + " size does not match the map");
    }
    if (m.version[i] < 0) return invalid(type, tile() + " negative version");
    const int cells = width * height;
    const int raw_size = (cells + 3) / 4 + cells;
    const int size = m.payload_size[i];
    if (size < 1 || size > T::MAX_TILE_PAYLOAD_BYTES)
      return invalid(type, tile() + " payload_size");
    if (m.encoding[i] == T::ENCODING_RAW) {
      if (size != raw_size) return invalid(type, tile() + " raw payload_size != cells layout");
      if (payload_offset + size > m.payload_bytes) return invalid(type, "payload overrun");
      const std::uint8_t* occupancy = m.payload.data() + payload_offset;
      for (int k = 0; k < cells; ++k) {
        if (((occupancy[k / 4] >> (2 * (k % 4))) & 3) == 3) {
          return invalid(type, tile() + " invalid occupancy code 3");
        }
      }
    } else if (m.encoding[i] != T::ENCODING_ZLIB) {
      return invalid(type, tile() + " unknown encoding " + std::to_string(m.encoding[i]));
    }
    for (int j = 0; j < i; ++j) {
      if (m.tile_x[j] == m.tile_x[i] && m.tile_y[j] == m.tile_y[i]) {
        return invalid(type, tile() + " repeats an earlier tile");
      }
    }
    payload_sum += size;
    payload_offset += size;
  }
  if (payload_sum != m.payload_bytes) return invalid(type, "payload_bytes != sum of payload_size");
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::tile_digest_t& m) {
  using T = deltamap::tile_digest_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  s = validateGeometry(m.geometry);
  if (!s.isOk()) return s;
  if (m.entry_count < 0 || m.entry_count > T::MAX_ENTRIES) return tooLarge(type, "entry_count");
  if (!sized(m.versions, m.entry_count)) return invalid(type, "versions size != entry_count");
  const std::int64_t total = static_cast<std::int64_t>(tilesAlong(m.geometry.width_cells)) *
                             tilesAlong(m.geometry.height_cells);
  if (m.total_tiles != total) return invalid(type, "total_tiles does not match the geometry");
  if (m.first_tile < 0 || static_cast<std::int64_t>(m.first_tile) + m.entry_count > total) {
    return invalid(type, "tile range outside the map");
  }
  for (std::int32_t v : m.versions) {
    if (v < 0) return invalid(type, "negative version");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::tile_request_t& m) {
  using T = deltamap::tile_request_t;
  const char* type = T::getTypeName();
  // A robot, or a person's tool (a map mirror asking for what it lacks).
  core::Status s = validateHeader(m.header, header_t::OPERATOR_ID);
  if (!s.isOk()) return s;
  if (m.header.sender_id == header_t::WORLD_SERVER_ID) {
    return invalid(type, "sender is the world server");
  }
  if (!robotIdOk(m.target_id)) return invalid(type, "target_id out of range");
  if (m.tile_count < 1 || m.tile_count > T::MAX_TILES) return tooLarge(type, "tile_count");
  if (!sized(m.tile_index, m.tile_count)) return invalid(type, "tile_index size != tile_count");
  for (std::int32_t index : m.tile_index) {
    if (index < 0 || index >= kMaxTileIndex) return invalid(type, "tile_index out of range");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::pose_t& m) {
  using T = deltamap::pose_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (!finiteWithin(m.x_m, kMaxCoordinateM) || !finiteWithin(m.y_m, kMaxCoordinateM) ||
      !angleOk(m.theta_rad)) {
    return invalid(type, "pose not finite or out of range");
  }
  if (!(m.match_quality == -1.0f || (m.match_quality >= 0.0f && m.match_quality <= 1.0f))) {
    return invalid(type, "match_quality not in [0, 1] or -1");
  }
  if (m.tracking_state < T::TRACKING_INITIALISING || m.tracking_state > T::TRACKING_LOST) {
    return invalid(type, "unknown tracking_state");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::laser_scan_t& m) {
  using T = deltamap::laser_scan_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (m.beam_count < 0 || m.beam_count > T::MAX_BEAMS) return tooLarge(type, "beam_count");
  if (!sized(m.ranges_m, m.beam_count) || !sized(m.flags, m.beam_count)) {
    return invalid(type, "array sizes differ from beam_count");
  }
  if (!finiteWithin(m.angle_min_rad, 2.0 * kPi) ||
      !finiteWithin(m.angle_increment_rad * m.beam_count, 2.0 * kPi + kAngleSlackRad)) {
    return invalid(type, "beam angles not finite or beyond 2 pi");
  }
  if (!(m.range_min_m >= 0.0f && m.range_max_m > m.range_min_m && m.range_max_m <= kMaxRangeM)) {
    return invalid(type, "range limits not 0 <= min < max <= 1000 m");
  }
  constexpr int kKnownFlags = T::FLAG_INVALID | T::FLAG_DAZZLE | T::FLAG_OVERFLOW;
  for (int i = 0; i < m.beam_count; ++i) {
    if ((m.flags[i] & ~kKnownFlags) != 0) return invalid(type, "unknown beam flag");
    if (m.flags[i] == T::FLAG_OK && !(std::isfinite(m.ranges_m[i]) && m.ranges_m[i] >= 0.0f)) {
      return invalid(type, "beam " + std::to_string(i) + " range not finite and >= 0");
    }
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::odometry_t& m) {
  using T = deltamap::odometry_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (!finiteWithin(m.x_m, kMaxCoordinateM) || !finiteWithin(m.y_m, kMaxCoordinateM) ||
      !angleOk(m.theta_rad)) {
    return invalid(type, "pose not finite or out of range");
  }
  if (!finiteWithin(m.v_mps, kMaxSpeedMps) || !finiteWithin(m.w_radps, kMaxTurnRateRadps)) {
    return invalid(type, "velocity not finite or out of range");
  }
  if (!(m.battery_v >= 0.0f && m.battery_v <= kMaxBatteryV)) {
    return invalid(type, "battery_v not in [0, 100]");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::velocity_command_t& m) {
  using T = deltamap::velocity_command_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header, header_t::OPERATOR_ID);
  if (!s.isOk()) return s;
  if (m.header.sender_id == header_t::WORLD_SERVER_ID)
    return invalid(type, "sender is the world server");
  if (!robotIdOk(m.target_id)) return invalid(type, "target_id out of range");
  if (!finiteWithin(m.v_mps, kMaxSpeedMps) || !finiteWithin(m.w_radps, kMaxTurnRateRadps)) {
    return invalid(type, "velocity not finite or out of range");
  }
  if (m.timeout_ms < 1 || m.timeout_ms > T::MAX_TIMEOUT_MS) {
    return invalid(type, "timeout_ms not in 1..MAX_TIMEOUT_MS");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::sim_clock_t& m) {
  using T = deltamap::sim_clock_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header, header_t::WORLD_SERVER_ID);
  if (!s.isOk()) return s;
  if (m.header.sender_id != header_t::WORLD_SERVER_ID) {
    return invalid(type, "sender is not the world server");
  }
  if (m.sim_time_us < 0) return invalid(type, "negative sim_time_us");
  if (!(std::isfinite(m.real_time_factor) && m.real_time_factor >= 0.0f)) {
    return invalid(type, "real_time_factor not finite and >= 0");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::robot_status_t& m) {
  using T = deltamap::robot_status_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (m.mode < T::MODE_STARTING || m.mode > T::MODE_FAULT) return invalid(type, "unknown mode");
  if (!(m.change_score >= 0.0f && m.change_score <= 1.0f)) {
    return invalid(type, "change_score not in [0, 1]");
  }
  if (m.scans_stored < 0 || m.active_goal_id < -1 || m.goal_queue_length < 0 || m.uptime_us < 0) {
    return invalid(type, "negative count or time");
  }
  if (m.counter_count < 0 || m.counter_count > T::MAX_COUNTERS)
    return tooLarge(type, "counter_count");
  if (!sized(m.counter_name, m.counter_count) || !sized(m.counter_value, m.counter_count)) {
    return invalid(type, "array sizes differ from counter_count");
  }
  for (int i = 0; i < m.counter_count; ++i) {
    const std::string& name = m.counter_name[i];
    if (name.empty() || name.size() > static_cast<std::size_t>(T::MAX_NAME_LENGTH)) {
      return invalid(type, "counter name length not in 1..MAX_NAME_LENGTH");
    }
    for (char c : name) {
      if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.')) {
        return invalid(type, "counter name has a character outside [a-z0-9_.]");
      }
    }
    if (m.counter_value[i] < 0) return invalid(type, "negative counter " + name);
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::auction_call_t& m) {
  using T = deltamap::auction_call_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (m.auction_id < 0 || m.goal_id < 0 || m.round < 0 || m.epoch < 0) {
    return invalid(type, "negative id");
  }
  if (!finiteWithin(m.goal_x_m, kMaxCoordinateM) || !finiteWithin(m.goal_y_m, kMaxCoordinateM)) {
    return invalid(type, "goal not finite or beyond 1e6 m");
  }
  if (m.bid_timeout_ms < 1 || m.bid_timeout_ms > T::MAX_TIMEOUT_MS) {
    return invalid(type, "bid_timeout_ms not in 1..MAX_TIMEOUT_MS");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::bid_t& m) {
  const char* type = deltamap::bid_t::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (!robotIdOk(m.auctioneer_id)) return invalid(type, "auctioneer_id out of range");
  if (m.auction_id < 0 || m.goal_id < 0 || m.round < 0 || m.queue_length < 0) {
    return invalid(type, "negative id");
  }
  if (!(std::isfinite(m.cost_m) && m.cost_m >= 0.0)) return invalid(type, "cost_m not finite >= 0");
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::award_t& m) {
  using T = deltamap::award_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (m.auction_id < 0 || m.goal_id < 0 || m.round < 0 || m.epoch < 0) {
    return invalid(type, "negative id");
  }
  if (!robotIdOk(m.winner_id)) return invalid(type, "winner_id out of range");
  if (!finiteWithin(m.goal_x_m, kMaxCoordinateM) || !finiteWithin(m.goal_y_m, kMaxCoordinateM)) {
    return invalid(type, "goal not finite or beyond 1e6 m");
  }
  if (!(std::isfinite(m.winning_cost_m) && m.winning_cost_m >= 0.0)) {
    return invalid(type, "winning_cost_m not finite >= 0");
  }
  if (m.ack_timeout_ms < 1 || m.ack_timeout_ms > T::MAX_TIMEOUT_MS) {
    return invalid(type, "ack_timeout_ms not in 1..MAX_TIMEOUT_MS");
  }
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::award_ack_t& m) {
  const char* type = deltamap::award_ack_t::getTypeName();
  core::Status s = validateHeader(m.header);
  if (!s.isOk()) return s;
  if (!robotIdOk(m.auctioneer_id)) return invalid(type, "auctioneer_id out of range");
  if (m.auction_id < 0 || m.goal_id < 0 || m.round < 0) return invalid(type, "negative id");
  return core::Status::ok();
}

core::Status validateMessage(const deltamap::goal_t& m) {
  using T = deltamap::goal_t;
  const char* type = T::getTypeName();
  core::Status s = validateHeader(m.header, header_t::OPERATOR_ID);
  if (!s.isOk()) return s;
  if (m.header.sender_id == header_t::WORLD_SERVER_ID)
    return invalid(type, "sender is the world server");
  if (!robotIdOk(m.robot_id)) return invalid(type, "robot_id out of range");
  if (!(robotIdOk(m.owner_id) || m.owner_id == header_t::OPERATOR_ID)) {
    return invalid(type, "owner_id out of range");
  }
  if (m.goal_id < 0 || m.round < 0 || m.epoch < 0) return invalid(type, "negative goal_id");
  if (!finiteWithin(m.x_m, kMaxCoordinateM) || !finiteWithin(m.y_m, kMaxCoordinateM)) {
    return invalid(type, "goal not finite or beyond 1e6 m");
  }
  if (m.source < T::SOURCE_AUCTION || m.source > T::SOURCE_OPERATOR)
    return invalid(type, "unknown source");
  if (m.state < T::STATE_ASSIGNED || m.state > T::STATE_ABANDONED)
    return invalid(type, "unknown state");
  return core::Status::ok();
}

#define DELTAMAP_CHECKED_DECODE(TYPE)                                                   \
  core::Status checkedDecode(const void* data, std::size_t size, deltamap::TYPE* msg) { \
    return decodeChecked(data, size, msg);                                              \
  }
DELTAMAP_CHECKED_DECODE(map_tiles_t)
DELTAMAP_CHECKED_DECODE(tile_digest_t)
DELTAMAP_CHECKED_DECODE(tile_request_t)
DELTAMAP_CHECKED_DECODE(pose_t)
DELTAMAP_CHECKED_DECODE(laser_scan_t)
DELTAMAP_CHECKED_DECODE(odometry_t)
DELTAMAP_CHECKED_DECODE(velocity_command_t)
DELTAMAP_CHECKED_DECODE(sim_clock_t)
DELTAMAP_CHECKED_DECODE(robot_status_t)
DELTAMAP_CHECKED_DECODE(auction_call_t)
DELTAMAP_CHECKED_DECODE(bid_t)
DELTAMAP_CHECKED_DECODE(award_t)
DELTAMAP_CHECKED_DECODE(award_ack_t)
DELTAMAP_CHECKED_DECODE(goal_t)
#undef DELTAMAP_CHECKED_DECODE

void reserveMessage(deltamap::map_tiles_t* m) {
  using T = deltamap::map_tiles_t;
  m->tile_x.reserve(T::MAX_TILES);
  m->tile_y.reserve(T::MAX_TILES);
  m->width_cells.reserve(T::MAX_TILES);
  m->height_cells.reserve(T::MAX_TILES);
  m->version.reserve(T::MAX_TILES);
  m->raw_crc32.reserve(T::MAX_TILES);
  m->encoding.reserve(T::MAX_TILES);
  m->payload_size.reserve(T::MAX_TILES);
  m->payload.reserve(T::MAX_ENCODED_BYTES);
}
void reserveMessage(deltamap::tile_digest_t* m) {
  m->versions.reserve(deltamap::tile_digest_t::MAX_ENTRIES);
}
void reserveMessage(deltamap::tile_request_t* m) {
  m->tile_index.reserve(deltamap::tile_request_t::MAX_TILES);
}
void reserveMessage(deltamap::laser_scan_t* m) {
  m->ranges_m.reserve(deltamap::laser_scan_t::MAX_BEAMS);
  m->flags.reserve(deltamap::laser_scan_t::MAX_BEAMS);
}
void reserveMessage(deltamap::robot_status_t* m) {
  using T = deltamap::robot_status_t;
  m->counter_name.reserve(T::MAX_COUNTERS);
  m->counter_value.reserve(T::MAX_COUNTERS);
}

}  // namespace deltamap::hal
