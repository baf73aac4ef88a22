#pragma once

// One fuzz iteration over the map exchange engine's receive path (daemon::MapExchange::
// onMessage on every channel), shared by the libFuzzer target
// (tests/fuzz/exchange_on_message_fuzz.cpp) and the deterministic replay (tests/fuzz_replay).
//
// The input is a sequence of records: [selector][length: 2 bytes big-endian][bytes]. The
// selector's low 2 bits pick the channel (0 tiles, 1 digest, 2 request, 3 a channel that is not
// the exchange's); bit 7 puts that channel's LCM type hash in front of the bytes (so the fuzzer
// gets past the hash check); bits 2..5 advance the clock by that many 100 ms before the record.
// Each record goes to onMessage(), then poll() runs and the outbox is drained. A fresh robot (a
// tracking DeltaMapper over a 100 x 70 map, robot id 0) takes every input. Aborts
// (DELTAMAP_CHECK) when an invariant breaks: every message is counted once, the map changes
// only through an accepted batch, every outgoing message is a valid message of its channel
// within one frame.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/common/check.h"
#include "core/delta_mapper/delta_mapper.h"
#include "core/grid/ray_tracer.h"
#include "daemon/exchange/map_exchange.h"
#include "hal/lcm/checked_decode.h"

namespace deltamap::daemon {

// The map every fuzzed robot starts from: walls around and a few blocks.
inline const core::OccupancyGrid& fuzzPriorMap() {
  static const core::OccupancyGrid grid = [] {
    core::OccupancyGrid g(*core::GridGeometry::create({0, 0, 0}, 0.05, 100, 70),
                          core::OccupancyGridOptions());
    const auto& o = g.options();
    for (int y = 0; y < 70; ++y) {
      for (int x = 0; x < 100; ++x) {
        const bool wall = x < 2 || y < 2 || x >= 98 || y >= 68 ||
                          (x >= 30 && x < 36 && y >= 20 && y < 50) ||
                          (x >= 60 && x < 80 && y >= 40 && y < 46);
        g.setLogOdds(g.geometry().linear({x, y}), wall ? o.clamp_max : o.clamp_min);
      }
    }
    return g;
  }();
  return grid;
}

struct FuzzRobot {
  std::unique_ptr<core::DeltaMapper> mapper;
  std::unique_ptr<MapExchange> exchange;
};

// A robot tracking at (1.5, 1.5) m after one scan of the prior map, with its exchange.
inline FuzzRobot makeFuzzRobot(core::TimestampUs now_us) {
  FuzzRobot r;
  core::DeltaMapperOptions options;
  options.time_map.initial_value = 0.5;
  auto mapper = core::DeltaMapper::create(options, fuzzPriorMap());
  DELTAMAP_CHECK(mapper.isOk());
  r.mapper = std::move(*mapper);
  const core::Pose2 pose{1.5, 1.5, 0.4};
  core::Odometry odom;
  odom.stamp_us = now_us;
  odom.pose = pose;
  r.mapper->initialize(pose, odom);
  core::Scan scan;
  scan.stamp_us = now_us;
  scan.beam_count = 181;
  scan.angle_min_rad = -1.5707963;
  scan.angle_increment_rad = 3.1415926 / 180;
  scan.range_max_m = 8.0;
  for (int i = 0; i < scan.beam_count; ++i) {
    const auto hit =
        core::castRay(fuzzPriorMap(), pose.x_m, pose.y_m, pose.theta_rad + scan.angle(i), 8.0);
    scan.ranges_m[static_cast<std::size_t>(i)] = hit.hit ? static_cast<float>(hit.range_m) : 8.0f;
    scan.flags[static_cast<std::size_t>(i)] = hit.hit ? core::kBeamOk : core::kBeamOverflow;
  }
  r.mapper->onScan(scan);
  MapExchangeOptions xo;
  xo.robot_id = 0;
  xo.max_peers = 4;
  auto exchange = MapExchange::create(xo, *r.mapper);
  DELTAMAP_CHECK(exchange.isOk());
  r.exchange = std::move(*exchange);
  return r;
}

template <typename T>
void appendHashOf(std::vector<std::uint8_t>* out) {
  const std::uint64_t hash = static_cast<std::uint64_t>(T::getHash());
  for (int i = 7; i >= 0; --i) out->push_back(static_cast<std::uint8_t>(hash >> (8 * i)));
}

// Checks that an outgoing message decodes as the type of its channel.
inline void checkOutgoing(const OutgoingMessage& m) {
  DELTAMAP_CHECK(m.size > 0 &&
                 m.size <= static_cast<std::size_t>(deltamap::map_tiles_t::MAX_ENCODED_BYTES));
  DELTAMAP_CHECK(m.channel_name == exchangeChannelName(m.channel));
  switch (m.channel) {
    case ExchangeChannel::kTiles: {
      deltamap::map_tiles_t msg;
      DELTAMAP_CHECK(hal::checkedDecode(m.data, m.size, &msg).isOk());
      DELTAMAP_CHECK(msg.header.sender_id == 0);
      break;
    }
    case ExchangeChannel::kDigest: {
      deltamap::tile_digest_t msg;
      DELTAMAP_CHECK(hal::checkedDecode(m.data, m.size, &msg).isOk());
      break;
    }
    case ExchangeChannel::kTileRequest: {
      deltamap::tile_request_t msg;
      DELTAMAP_CHECK(hal::checkedDecode(m.data, m.size, &msg).isOk());
      DELTAMAP_CHECK(msg.target_id != 0);
      break;
    }
  }
}

inline std::uint64_t receivedTotal(const ExchangeCounters& c) {
  std::uint64_t n = 0;
  for (const ChannelCounters& ch : c.channel) n += ch.messages_received;
  return n;
}

inline void fuzzExchangeOnMessage(const std::uint8_t* data, std::size_t size) {
  core::TimestampUs now_us = 1000000;
  FuzzRobot robot = makeFuzzRobot(now_us);
  MapExchange& e = *robot.exchange;
  core::DeltaMapper* mapper = robot.mapper.get();
  std::size_t pos = 0;
  std::vector<std::uint8_t> bytes;
  while (pos < size) {
    const std::uint8_t selector = data[pos++];
    std::size_t length = 0;
    if (pos + 2 <= size) {
      length = static_cast<std::size_t>(data[pos]) << 8 | data[pos + 1];
      pos += 2;
    } else {
      pos = size;
    }
    if (length > size - pos) length = size - pos;
    const int channel = selector & 3;
    bytes.clear();
    if ((selector & 0x80) != 0) {
      if (channel == 0 || channel == 3) appendHashOf<deltamap::map_tiles_t>(&bytes);
      if (channel == 1) appendHashOf<deltamap::tile_digest_t>(&bytes);
      if (channel == 2) appendHashOf<deltamap::tile_request_t>(&bytes);
    }
    bytes.insert(bytes.end(), data + pos, data + pos + length);
    pos += length;
    now_us += ((selector >> 2) & 15) * 100000;

    const ExchangeCounters before = e.counters();
    const std::vector<std::int16_t> map_before = mapper->map().data();
    const char* name = channel == 3 ? "DELTAMAP_BOGUS"
                                    : exchangeChannelName(static_cast<ExchangeChannel>(channel));
    e.onMessage(name, bytes.data(), bytes.size(), now_us, mapper);
    const ExchangeCounters& after = e.counters();
    if (channel == 3) {
      DELTAMAP_CHECK(after.refused[static_cast<std::size_t>(RefuseReason::kUnknownChannel)] ==
                     before.refused[static_cast<std::size_t>(RefuseReason::kUnknownChannel)] + 1);
      DELTAMAP_CHECK(receivedTotal(after) == receivedTotal(before));
    } else {
      DELTAMAP_CHECK(receivedTotal(after) == receivedTotal(before) + 1);
    }
    if (after.batches_accepted == before.batches_accepted) {
      DELTAMAP_CHECK(mapper->map().data() == map_before);
    }
    e.poll(mapper, now_us);
    e.drain([](const OutgoingMessage& m) { checkOutgoing(m); });
  }
}

}  // namespace deltamap::daemon
