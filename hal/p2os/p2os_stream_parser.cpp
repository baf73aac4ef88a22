#include "hal/p2os/p2os_stream_parser.h"

#include <cstring>

#include "core/common/check.h"
#include "hal/p2os/p2os_codec.h"

namespace deltamap::hal::p2os {

StreamParser::StreamParser(std::uint8_t* buffer, std::size_t capacity)
    : buffer_(buffer), capacity_(capacity) {
  DELTAMAP_CHECK(buffer != nullptr);
  DELTAMAP_CHECK(capacity >= kMaxPacketBytes);
}

void StreamParser::compact() {
  start_ += pending_;
  pending_ = 0;
  if (start_ == 0) return;
  const std::size_t n = end_ - start_;
  if (n > 0) std::memmove(buffer_, buffer_ + start_, n);
  start_ = 0;
  end_ = n;
}

std::size_t StreamParser::append(const std::uint8_t* data, std::size_t size) {
  std::size_t space = 0;
  std::uint8_t* dst = writePointer(&space);
  const std::size_t n = size < space ? size : space;
  if (n > 0) std::memcpy(dst, data, n);
  commit(n);
  counters_.rejected_bytes += size - n;
  return n;
}

std::uint8_t* StreamParser::writePointer(std::size_t* space) {
  compact();
  *space = capacity_ - end_;
  return buffer_ + end_;
}

void StreamParser::commit(std::size_t size) {
  DELTAMAP_CHECK(size <= capacity_ - end_);
  end_ += size;
}

bool StreamParser::next(PacketView* packet) {
  start_ += pending_;
  pending_ = 0;
  for (;;) {
    const std::size_t avail = end_ - start_;
    if (avail == 0) {
      start_ = end_ = 0;
      return false;
    }
    if (buffer_[start_] != kHeader1) {
      const void* fa = std::memchr(buffer_ + start_, kHeader1, avail);
      const std::size_t skip =
          fa == nullptr
              ? avail
              : static_cast<std::size_t>(static_cast<const std::uint8_t*>(fa) - (buffer_ + start_));
      counters_.skipped_bytes += skip;
      start_ += skip;
      continue;
    }
    if (avail < 2) return false;
    if (buffer_[start_ + 1] != kHeader2) {
      ++counters_.skipped_bytes;
      ++start_;
      continue;
    }
    if (avail < 3) return false;
    const std::size_t count = buffer_[start_ + 2];
    if (count < kMinCount) {
      ++counters_.count_errors;
      ++counters_.skipped_bytes;
      ++start_;
      continue;
    }
    const std::size_t total = kHeaderBytes + count;
    if (avail < total) return false;
    if (validatePacket(buffer_ + start_, total) != CodecStatus::kOk) {
      // Re-hunt inside the bytes of the bad packet: only its FA is dropped.
      ++counters_.checksum_errors;
      ++counters_.skipped_bytes;
      ++start_;
      continue;
    }
    ++counters_.packets;
    packet->data = buffer_ + start_;
    packet->size = total;
    pending_ = total;
    return true;
  }
}

void StreamParser::reset() { start_ = end_ = pending_ = 0; }

StreamState StreamParser::state() const {
  const std::size_t begin = start_ + pending_;
  const std::size_t avail = end_ - begin;
  if (avail == 0 || buffer_[begin] != kHeader1) return StreamState::kHunting;
  if (avail == 1) return StreamState::kHeader2;
  if (avail == 2) return StreamState::kCount;
  return StreamState::kBody;
}

}  // namespace deltamap::hal::p2os
