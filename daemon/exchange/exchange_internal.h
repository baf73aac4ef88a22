#pragma once

// Pieces shared by MapExchange and MapMirror (not part of the public API): the sequence-number
// rule, the fixed-capacity outbox, per-sender bookkeeping.

#include <array>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "core/types/time.h"
#include "daemon/exchange/exchange_types.h"
#include "deltamap/map_tiles_t.hpp"

namespace deltamap::daemon::internal {

constexpr core::TimestampUs kNever = std::numeric_limits<core::TimestampUs>::min() / 2;

// What a received seq means, given the last accepted seq (-1: none yet) of that sender and
// channel (lcmtypes/README.md: 0, 1, 2, ...; gaps are losses; 0 again is a restart).
enum class SeqVerdict { kAccept, kRestart, kDuplicate, kOutOfOrder };

inline SeqVerdict judgeSeq(std::int64_t last, std::int64_t seq, int restart_gap) {
  if (last < 0 || seq > last) return SeqVerdict::kAccept;
  if (seq == last) return SeqVerdict::kDuplicate;
  if (seq == 0 || last - seq > restart_gap) return SeqVerdict::kRestart;
  return SeqVerdict::kOutOfOrder;
}

// Fixed-capacity FIFO of encoded messages; slots are reserved once.
class Outbox {
 public:
  static constexpr int kSlotBytes = deltamap::map_tiles_t::MAX_ENCODED_BYTES;

  explicit Outbox(int slots) : slots_(static_cast<std::size_t>(slots)) {}

  bool full() const { return count_ == static_cast<int>(slots_.size()); }
  int size() const { return count_; }
  int freeSlots() const { return static_cast<int>(slots_.size()) - count_; }

  // Encodes msg into the next free slot; false when full (or the message is too large, which
  // senders prevent). Counts the message in *counters.
  template <typename Message>
  bool push(ExchangeChannel channel, const Message& msg, ExchangeCounters* counters) {
    if (full()) {
      ++counters->outbox_full;
      return false;
    }
    Slot& slot = slots_[static_cast<std::size_t>((head_ + count_) % slots_.size())];
    const int size = msg.encode(slot.bytes.data(), 0, kSlotBytes);
    if (size <= 0) return false;
    slot.channel = channel;
    slot.size = size;
    ++count_;
    ChannelCounters& c = counters->channel[static_cast<std::size_t>(channel)];
    ++c.messages_sent;
    c.bytes_sent += static_cast<std::uint64_t>(size);
    return true;
  }

  bool pop(OutgoingMessage* out) {
    if (count_ == 0) return false;
    const Slot& slot = slots_[static_cast<std::size_t>(head_)];
    out->channel = slot.channel;
    out->channel_name = exchangeChannelName(slot.channel);
    out->data = slot.bytes.data();
    out->size = static_cast<std::size_t>(slot.size);
    head_ = (head_ + 1) % static_cast<int>(slots_.size());
    --count_;
    return true;
  }

 private:
  struct Slot {
    ExchangeChannel channel = ExchangeChannel::kTiles;
    int size = 0;
    std::array<std::uint8_t, kSlotBytes> bytes{};
  };
  std::vector<Slot> slots_;
  int head_ = 0;
  int count_ = 0;
};

// A token bucket (tiles per second), refilled from now_us.
class TokenBucket {
 public:
  TokenBucket(double rate_per_s, double burst) : rate_(rate_per_s), burst_(burst), tokens_(burst) {}
  void refill(core::TimestampUs now_us) {
    if (last_us_ != kNever && now_us > last_us_) {
      tokens_ += rate_ * core::usToSeconds(now_us - last_us_);
      if (tokens_ > burst_) tokens_ = burst_;
    }
    if (last_us_ == kNever || now_us > last_us_) last_us_ = now_us;
  }
  bool take() {
    if (tokens_ < 1.0) return false;
    tokens_ -= 1.0;
    return true;
  }
  void refund(int n = 1) { tokens_ += n; }

 private:
  double rate_, burst_, tokens_;
  core::TimestampUs last_us_ = kNever;
};

// A set of tile indices with FIFO order and O(1) membership, reserved for every tile.
class TileQueue {
 public:
  explicit TileQueue(int tiles)
      : member_(static_cast<std::size_t>(tiles), 0), ring_(static_cast<std::size_t>(tiles), 0) {}
  bool contains(int t) const { return member_[static_cast<std::size_t>(t)] != 0; }
  int size() const { return count_; }
  bool empty() const { return count_ == 0; }
  // Adds t unless present; false when it was present.
  bool add(int t) {
    if (contains(t)) return false;
    member_[static_cast<std::size_t>(t)] = 1;
    ring_[static_cast<std::size_t>((head_ + count_) % ring_.size())] = t;
    ++count_;
    return true;
  }
  int front() const { return ring_[static_cast<std::size_t>(head_)]; }
  // Puts t back at the front (it was just popped and could not go out).
  void pushFront(int t) {
    member_[static_cast<std::size_t>(t)] = 1;
    head_ = (head_ + static_cast<int>(ring_.size()) - 1) % static_cast<int>(ring_.size());
    ring_[static_cast<std::size_t>(head_)] = t;
    ++count_;
  }
  void popFront() {
    member_[static_cast<std::size_t>(front())] = 0;
    head_ = (head_ + 1) % static_cast<int>(ring_.size());
    --count_;
  }
  void clear() {
    while (!empty()) popFront();
  }

 private:
  std::vector<std::uint8_t> member_;
  std::vector<int> ring_;
  int head_ = 0;
  int count_ = 0;
};

}  // namespace deltamap::daemon::internal
