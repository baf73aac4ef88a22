#pragma once

// One fuzz iteration over checked LCM decoding (hal/lcm/checked_decode.h), shared by the
// libFuzzer target (tests/fuzz/lcm_checked_decode_fuzz.cpp) and the deterministic replay
// (tests/fuzz_replay). The first input byte picks the message type (low 4 bits, modulo the 14
// types) and, when its top bit is set, puts that type's 8-byte hash in front of the rest so the
// fuzzer gets past the hash check. A decoded message must validate, re-encode to exactly the
// input bytes and decode again. Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/common/check.h"
#include "hal/lcm/checked_decode.h"

namespace deltamap::hal {

// Number of message types the fuzz selector byte chooses from.
constexpr int kFuzzLcmTypeCount = 14;

// The 8 big-endian bytes LCM puts in front of every encoded T.
template <typename T>
void appendLcmHash(std::vector<std::uint8_t>* out) {
  const std::uint64_t hash = static_cast<std::uint64_t>(T::getHash());
  for (int i = 7; i >= 0; --i) out->push_back(static_cast<std::uint8_t>(hash >> (8 * i)));
}

template <typename T>
void fuzzCheckedDecodeAs(bool with_hash, const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> bytes;
  if (with_hash) appendLcmHash<T>(&bytes);
  bytes.insert(bytes.end(), data, data + size);
  T msg;
  const core::Status status = checkedDecode(bytes.data(), bytes.size(), &msg);
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.code() == core::StatusCode::kDataLoss ||
                   status.code() == core::StatusCode::kInvalidArgument ||
                   status.code() == core::StatusCode::kOutOfRange);
    DELTAMAP_CHECK(!status.message().empty());
    return;
  }
  DELTAMAP_CHECK(validateMessage(msg).isOk());
  const int encoded_size = msg.getEncodedSize();
  DELTAMAP_CHECK(encoded_size == static_cast<int>(bytes.size()));
  std::vector<std::uint8_t> again(static_cast<std::size_t>(encoded_size));
  DELTAMAP_CHECK(msg.encode(again.data(), 0, encoded_size) == encoded_size);
  DELTAMAP_CHECK(again == bytes);
  // Decoding into a reserved message (the receivers' no-allocation path) gives the same.
  T reserved;
  reserveMessage(&reserved);
  DELTAMAP_CHECK(checkedDecode(again.data(), again.size(), &reserved).isOk());
  std::vector<std::uint8_t> third(static_cast<std::size_t>(encoded_size));
  DELTAMAP_CHECK(reserved.encode(third.data(), 0, encoded_size) == encoded_size);
  DELTAMAP_CHECK(third == bytes);
}

template <typename T>
core::Status decodeAs(bool with_hash, const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> bytes;
  if (with_hash) appendLcmHash<T>(&bytes);
  bytes.insert(bytes.end(), data, data + size);
  T msg;
  return checkedDecode(bytes.data(), bytes.size(), &msg);
}

// Runs Body<T>::run(with_hash, data, size) for the type T the selector byte picks.
template <template <typename> class Body, typename R>
R dispatchFuzzSelector(const std::uint8_t* data, std::size_t size) {
  const bool with_hash = (data[0] & 0x80) != 0;
  const int type = (data[0] & 0x0F) % kFuzzLcmTypeCount;
  ++data;
  --size;
  switch (type) {
    case 0:
      return Body<deltamap::map_tiles_t>::run(with_hash, data, size);
    case 1:
      return Body<deltamap::tile_digest_t>::run(with_hash, data, size);
    case 2:
      return Body<deltamap::tile_request_t>::run(with_hash, data, size);
    case 3:
      return Body<deltamap::pose_t>::run(with_hash, data, size);
    case 4:
      return Body<deltamap::laser_scan_t>::run(with_hash, data, size);
    case 5:
      return Body<deltamap::odometry_t>::run(with_hash, data, size);
    case 6:
      return Body<deltamap::velocity_command_t>::run(with_hash, data, size);
    case 7:
      return Body<deltamap::sim_clock_t>::run(with_hash, data, size);
    case 8:
      return Body<deltamap::robot_status_t>::run(with_hash, data, size);
    case 9:
      return Body<deltamap::auction_call_t>::run(with_hash, data, size);
    case 10:
      return Body<deltamap::bid_t>::run(with_hash, data, size);
    case 11:
      return Body<deltamap::award_t>::run(with_hash, data, size);
    case 12:
      return Body<deltamap::award_ack_t>::run(with_hash, data, size);
    default:
      return Body<deltamap::goal_t>::run(with_hash, data, size);
  }
}

template <typename T>
struct DecodeBody {
  static core::Status run(bool with_hash, const std::uint8_t* data, std::size_t size) {
    return decodeAs<T>(with_hash, data, size);
  }
};

// Checked decoding of a seed (selector byte + message) as the type it names.
inline core::Status fuzzSeedStatus(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return core::Status(core::StatusCode::kDataLoss, "empty seed");
  return dispatchFuzzSelector<DecodeBody, core::Status>(data, size);
}

inline void fuzzCheckedDecode(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  const bool with_hash = (data[0] & 0x80) != 0;
  const int type = (data[0] & 0x0F) % kFuzzLcmTypeCount;
  ++data;
  --size;
  switch (type) {
    case 0:
      return fuzzCheckedDecodeAs<deltamap::map_tiles_t>(with_hash, data, size);
    case 1:
      return fuzzCheckedDecodeAs<deltamap::tile_digest_t>(with_hash, data, size);
    case 2:
      return fuzzCheckedDecodeAs<deltamap::tile_request_t>(with_hash, data, size);
    case 3:
      return fuzzCheckedDecodeAs<deltamap::pose_t>(with_hash, data, size);
    case 4:
      return fuzzCheckedDecodeAs<deltamap::laser_scan_t>(with_hash, data, size);
    case 5:
      return fuzzCheckedDecodeAs<deltamap::odometry_t>(with_hash, data, size);
    case 6:
      return fuzzCheckedDecodeAs<deltamap::velocity_command_t>(with_hash, data, size);
    case 7:
      return fuzzCheckedDecodeAs<deltamap::sim_clock_t>(with_hash, data, size);
    case 8:
      return fuzzCheckedDecodeAs<deltamap::robot_status_t>(with_hash, data, size);
    case 9:
      return fuzzCheckedDecodeAs<deltamap::auction_call_t>(with_hash, data, size);
    case 10:
      return fuzzCheckedDecodeAs<deltamap::bid_t>(with_hash, data, size);
    case 11:
      return fuzzCheckedDecodeAs<deltamap::award_t>(with_hash, data, size);
    case 12:
      return fuzzCheckedDecodeAs<deltamap::award_ack_t>(with_hash, data, size);
    default:
      return fuzzCheckedDecodeAs<deltamap::goal_t>(with_hash, data, size);
  }
}

}  // namespace deltamap::hal
