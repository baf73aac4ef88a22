#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/types/grid_geometry.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "daemon/exchange/exchange_types.h"

namespace deltamap::daemon {

struct MapMirrorOptions {
  int max_senders = 16;  // robots mirrored; a further sender is refused (kTooManyPeers)
  // Largest map mirrored per sender (cells); a sender whose geometry is larger is refused.
  std::int64_t max_cells = 16LL * 1024 * 1024;
  // Ask the robots for what we lack (tiles never received, versions newer than ours), as
  // header_t::OPERATOR_ID. Off: listen only.
  bool request_missing = true;
  double request_interval_s = 1.0;  // at most one request per sender per interval
  double request_retry_s = 3.0;     // a tile asked for is not asked again before this
  int max_request_tiles = 64;       // 1..tile_request_t::MAX_TILES
  // Like MapExchangeOptions::restart_seq_gap.
  int restart_seq_gap = 16;
  core::Status validate() const;
};

// What a mirror knows of one sender's map: tri-state and time value per cell, as the sender
// last sent them, and per tile the version and when it arrived.
struct MirroredMap {
  int sender_id = -1;
  core::GridGeometry geometry;
  // Per cell, row-major: map_tiles_t::CELL_UNKNOWN / CELL_FREE / CELL_OCCUPIED.
  std::vector<std::uint8_t> cells;
  // Per cell: time value as sent (T = q / 255; 0 where no tile arrived yet).
  std::vector<std::uint8_t> time_values;
  int tiles_x = 0;
  int tiles_y = 0;
  std::vector<std::int32_t> tile_version;           // -1: never received
  std::vector<core::TimestampUs> tile_received_us;  // our clock; -1: never
  // From the newest accepted batch.
  std::int8_t tracking_state = 0;  // map_tiles_t::TRACKING_*
  float match_quality = -1.0f;
  core::TimestampUs last_batch_us = -1;  // our clock
  int tilesReceived() const;             // tiles with a version >= 0
};

// A passive copy of every robot's map built from the team's map_tiles_t batches, for tools
// (deltamap-view, the demo monitor, tests). It refuses malformed messages the same way the
// robots do, but keeps batches of senders that are not tracking (tools want to see them; the
// state is recorded). With request_missing it asks each robot for the tiles it lacks, with
// tile_request_t from header_t::OPERATOR_ID, guided by the robots' digests. No threads, no
// clock, no LCM: the caller feeds messages and drains the outbox like MapExchange. A sender's
// buffers are allocated when it first appears (tools are not real-time).
class MapMirror {
 public:
  static core::Result<std::unique_ptr<MapMirror>> create(const MapMirrorOptions& options);
  ~MapMirror();
  MapMirror(const MapMirror&) = delete;
  MapMirror& operator=(const MapMirror&) = delete;

  // One received message (any channel; channels other than the exchange's are refused).
  void onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us);
  // Sends due requests (with request_missing).
  void poll(core::TimestampUs now_us);
  // Takes the oldest outgoing message (a tile request); bytes valid until the next
  // onMessage() or poll().
  bool pop(OutgoingMessage* message);

  // Senders mirrored so far, in order of first appearance.
  int senderCount() const;
  const MirroredMap& sender(int index) const;
  // The mirror of robot sender_id, or null.
  const MirroredMap* findSender(int sender_id) const;
  // Sequence number bumped whenever any mirrored cell changed (for viewers that redraw).
  std::uint64_t changeCount() const;
  const ExchangeCounters& counters() const;

  class Impl;

 private:
  explicit MapMirror(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace deltamap::daemon
