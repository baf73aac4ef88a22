#pragma once

#include <cstddef>
#include <cstdint>

#include "core/types/status.h"
#include "deltamap/auction_call_t.hpp"
#include "deltamap/award_ack_t.hpp"
#include "deltamap/award_t.hpp"
#include "deltamap/bid_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "deltamap/laser_scan_t.hpp"
#include "deltamap/map_geometry_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/odometry_t.hpp"
#include "deltamap/pose_t.hpp"
#include "deltamap/robot_status_t.hpp"
#include "deltamap/sim_clock_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "deltamap/velocity_command_t.hpp"

// Checked decoding of deltamap LCM messages (DESIGN.md "Messages"): every length in the raw
// bytes is checked against the type's limits before LCM's generated decoder touches memory
// (that decoder would resize a vector to any count it reads, even a negative one), then the
// decoded message is validated semantically (schema version, sender id, counts vs. array sizes,
// geometry limits, finite numbers). Failures return kDataLoss (truncated, corrupt, wrong type)
// or kInvalidArgument / kOutOfRange (well-formed but out of limits); callers count them, e.g.
// with DecodeCounters. Decoding into a message whose vectors already hold the type's maximum
// capacity (reserveMessage) does not allocate; only failures allocate (the Status message).
namespace deltamap::hal {

// Largest buffer any checked decode accepts (LCM messages are at most a few kB here).
constexpr std::size_t kMaxEncodedMessageBytes = 64 * 1024;

// Validates a header: schema version and sender id in [min_sender_id, MAX_ROBOT_ID], seq >= 0.
core::Status validateHeader(const deltamap::header_t& header, int min_sender_id = 0);
// Validates a map geometry against map_geometry_t's limits (finite, resolution, cell counts).
core::Status validateGeometry(const deltamap::map_geometry_t& geometry);

// Semantic validation of a whole message (also usable by senders before publishing).
core::Status validateMessage(const deltamap::map_tiles_t& msg);
core::Status validateMessage(const deltamap::tile_digest_t& msg);
core::Status validateMessage(const deltamap::tile_request_t& msg);
core::Status validateMessage(const deltamap::pose_t& msg);
core::Status validateMessage(const deltamap::laser_scan_t& msg);
core::Status validateMessage(const deltamap::odometry_t& msg);
core::Status validateMessage(const deltamap::velocity_command_t& msg);
core::Status validateMessage(const deltamap::sim_clock_t& msg);
core::Status validateMessage(const deltamap::robot_status_t& msg);
core::Status validateMessage(const deltamap::auction_call_t& msg);
core::Status validateMessage(const deltamap::bid_t& msg);
core::Status validateMessage(const deltamap::award_t& msg);
core::Status validateMessage(const deltamap::award_ack_t& msg);
core::Status validateMessage(const deltamap::goal_t& msg);

// Decodes exactly size bytes (one whole LCM message, hash included) into *msg, reusing its
// storage, and validates it. On failure *msg holds unspecified (but valid C++) contents.
core::Status checkedDecode(const void* data, std::size_t size, deltamap::map_tiles_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::tile_digest_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::tile_request_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::pose_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::laser_scan_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::odometry_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::velocity_command_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::sim_clock_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::robot_status_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::auction_call_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::bid_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::award_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::award_ack_t* msg);
core::Status checkedDecode(const void* data, std::size_t size, deltamap::goal_t* msg);

// Reserves every vector of msg to the type's maximum count, so checked decoding never
// allocates (except robot_status_t counter names longer than std::string's inline buffer).
void reserveMessage(deltamap::map_tiles_t* msg);
void reserveMessage(deltamap::tile_digest_t* msg);
void reserveMessage(deltamap::tile_request_t* msg);
void reserveMessage(deltamap::laser_scan_t* msg);
void reserveMessage(deltamap::robot_status_t* msg);
// Fixed-size messages need no reservation.
template <typename T>
void reserveMessage(T*) {}

// Tally of checked-decode outcomes, one counter per failure kind (health counters).
struct DecodeCounters {
  std::uint64_t ok = 0;
  std::uint64_t data_loss = 0;  // truncated, corrupt, wrong type hash, bad lengths
  std::uint64_t invalid = 0;    // well-formed but outside the limits
  // Adds one outcome.
  void count(const core::Status& status) {
    if (status.isOk()) {
      ++ok;
    } else if (status.code() == core::StatusCode::kDataLoss) {
      ++data_loss;
    } else {
      ++invalid;
    }
  }
  std::uint64_t failures() const { return data_loss + invalid; }
};

}  // namespace deltamap::hal
