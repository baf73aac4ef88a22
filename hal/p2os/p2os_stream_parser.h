#pragma once

#include <cstddef>
#include <cstdint>

namespace deltamap::hal::p2os {

// Health counters of a StreamParser.
struct StreamCounters {
  std::uint64_t packets = 0;          // packets with a valid checksum
  std::uint64_t checksum_errors = 0;  // framed packets whose checksum failed
  std::uint64_t count_errors = 0;     // FA FB followed by a COUNT below 3
  std::uint64_t skipped_bytes = 0;    // bytes dropped while hunting for FA FB
  std::uint64_t rejected_bytes = 0;   // bytes append() could not take (buffer full)
};

// Where the parser stands at the start of its unconsumed bytes.
enum class StreamState { kHunting, kHeader2, kCount, kBody };

// A packet found by the parser; points into the parser's buffer and stays valid until the
// next append(), commit() or next() call.
struct PacketView {
  const std::uint8_t* data = nullptr;  // starts with FA FB COUNT
  std::size_t size = 0;
  std::uint8_t type() const { return data[3]; }
};

// Incremental P2OS packet framer over a caller-owned buffer (PX4 style, no allocation):
// hunts FA FB, bounds-checks COUNT, verifies the checksum, and after a bad checksum re-hunts
// from the byte after the bad packet's FA, so a real packet hidden inside garbage is found.
class StreamParser {
 public:
  // buffer must hold at least kMaxPacketBytes (258) bytes and outlive the parser.
  StreamParser(std::uint8_t* buffer, std::size_t capacity);

  // Copies in up to size bytes and returns how many were taken; call next() until it returns
  // false to make room.
  std::size_t append(const std::uint8_t* data, std::size_t size);
  // Zero-copy input: the free space at the end of the buffer (compacting first), to be filled
  // by a read() and then committed.
  std::uint8_t* writePointer(std::size_t* space);
  void commit(std::size_t size);
  // Finds the next valid packet among the buffered bytes; false when more bytes are needed.
  bool next(PacketView* packet);
  // Drops every buffered byte (after a flush or reconnect); counters are kept.
  void reset();

  StreamState state() const;
  std::size_t buffered() const { return end_ - start_ - pending_; }
  const StreamCounters& counters() const { return counters_; }

 private:
  void compact();

  std::uint8_t* buffer_;
  std::size_t capacity_;
  std::size_t start_ = 0;    // first unconsumed byte
  std::size_t end_ = 0;      // one past the last buffered byte
  std::size_t pending_ = 0;  // size of the packet last returned, consumed on the next call
  StreamCounters counters_;
};

}  // namespace deltamap::hal::p2os
