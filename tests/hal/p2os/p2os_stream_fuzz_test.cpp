// Deterministic, fixed-iteration fuzzing of the P2OS receive path: valid SIP / CONFIGpac /
// SYNC2 streams mutated by bit flips, drops, insertions and duplications, plus random bytes.

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_stream_parser.h"
#include "tests/hal/p2os/p2os_stream_fuzz_body.h"

namespace deltamap::hal::p2os {
namespace {

using Bytes = std::vector<std::uint8_t>;

void appendPacket(Bytes* out, const std::uint8_t* data, std::size_t size) {
  out->insert(out->end(), data, data + size);
}

// A stream of valid robot packets built from rng.
Bytes validStream(std::mt19937* rng, int packets) {
  Bytes out;
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  std::uniform_int_distribution<int> any(0, 65535);
  for (int i = 0; i < packets; ++i) {
    switch (any(*rng) % 4) {
      case 0:
      case 1: {
        Sip sip;
        sip.type = kTypeSipMoving;
        sip.x_pos = static_cast<std::uint16_t>(any(*rng));
        sip.y_pos = static_cast<std::uint16_t>(any(*rng));
        sip.th_pos = static_cast<std::int16_t>(any(*rng) - 32768);
        sip.left_vel = static_cast<std::int16_t>(any(*rng) - 32768);
        sip.sonar_count = static_cast<std::uint8_t>(any(*rng) % 17);
        EXPECT_EQ(buildSip(sip, buf.data(), buf.size(), &n), CodecStatus::kOk);
        break;
      }
      case 2: {
        ConfigPac c;
        c.robot_type.assign("Pioneer");
        c.name.assign("fuzz");
        c.watchdog_ms = static_cast<std::uint16_t>(any(*rng));
        EXPECT_EQ(buildConfigPac(c, buf.data(), buf.size(), &n), CodecStatus::kOk);
        break;
      }
      default: {
        RobotIdentity id;
        id.name.assign("r");
        id.robot_class.assign("Pioneer");
        id.subclass.assign("p3dx-sh");
        EXPECT_EQ(buildSync2Reply(id, buf.data(), buf.size(), &n), CodecStatus::kOk);
        break;
      }
    }
    appendPacket(&out, buf.data(), n);
  }
  return out;
}

void mutate(Bytes* stream, std::mt19937* rng) {
  std::uniform_int_distribution<int> any(0, 255);
  const int mutations = 1 + any(*rng) % 8;
  for (int m = 0; m < mutations && !stream->empty(); ++m) {
    std::uniform_int_distribution<std::size_t> pos(0, stream->size() - 1);
    const std::size_t p = pos(*rng);
    switch (any(*rng) % 5) {
      case 0:
        (*stream)[p] ^= static_cast<std::uint8_t>(1u << (any(*rng) % 8));
        break;
      case 1:
        stream->erase(stream->begin() + static_cast<long>(p));
        break;
      case 2:
        stream->insert(stream->begin() + static_cast<long>(p),
                       static_cast<std::uint8_t>(any(*rng)));
        break;
      case 3:
        stream->insert(stream->begin() + static_cast<long>(p), {0xFA, 0xFB});
        break;
      default:
        (*stream)[p] = static_cast<std::uint8_t>(any(*rng));
        break;
    }
  }
}

TEST(P2osStreamFuzzTest, MutatedValidStreamsNeverBreakInvariants) {
  std::mt19937 rng(20261214);
  for (int iteration = 0; iteration < 3000; ++iteration) {
    Bytes stream = validStream(&rng, 1 + iteration % 6);
    mutate(&stream, &rng);
    stream.insert(stream.begin(), static_cast<std::uint8_t>(iteration));  // chunk selector
    fuzzP2osStream(stream.data(), stream.size());
  }
}

TEST(P2osStreamFuzzTest, RandomBytesNeverBreakInvariants) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> any(0, 255);
  for (int iteration = 0; iteration < 2000; ++iteration) {
    Bytes stream(static_cast<std::size_t>(any(rng)) * 4);
    for (auto& b : stream) b = static_cast<std::uint8_t>(any(rng) < 40 ? 0xFA : any(rng));
    fuzzP2osStream(stream.data(), stream.size());
  }
}

// Every packet of an unmutated stream is found whatever the read size, and a single damaged
// packet costs at most that packet plus the one it may swallow.
TEST(P2osStreamFuzzTest, SingleFaultLosesAtMostTwoPackets) {
  std::mt19937 rng(99);
  for (int iteration = 0; iteration < 500; ++iteration) {
    const int count = 8;
    Bytes stream = validStream(&rng, count);
    Bytes damaged = stream;
    std::uniform_int_distribution<std::size_t> pos(0, damaged.size() - 1);
    const std::size_t p = pos(rng);
    if (iteration % 2 == 0) {
      damaged[p] ^= 0x10;
    } else {
      damaged.erase(damaged.begin() + static_cast<long>(p));
    }
    for (const Bytes* s : {&stream, &damaged}) {
      std::array<std::uint8_t, kMaxPacketBytes> buffer{};
      StreamParser parser(buffer.data(), buffer.size());
      std::size_t at = 0;
      int found = 0;
      while (at < s->size()) {
        at += parser.append(s->data() + at, std::min<std::size_t>(5, s->size() - at));
        PacketView view;
        while (parser.next(&view)) ++found;
      }
      if (s == &stream) {
        EXPECT_EQ(found, count);
      } else {
        EXPECT_GE(found, count - 2) << "iteration " << iteration;
        EXPECT_LE(found, count);
      }
    }
  }
}

}  // namespace
}  // namespace deltamap::hal::p2os
