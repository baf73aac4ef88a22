// CPU cost of the P2OS receive path per SIP (spec §B6): decode alone, and stream framing +
// checksum + decode + odometry integration as the driver's reader thread does it.

#include <benchmark/benchmark.h>

#include <array>
#include <cstdint>
#include <vector>

#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_odometry.h"
#include "hal/p2os/p2os_stream_parser.h"

namespace deltamap::hal::p2os {
namespace {

std::vector<std::uint8_t> sipBytes(int sonar, std::uint16_t x) {
  Sip sip;
  sip.type = kTypeSipMoving;
  sip.x_pos = x;
  sip.y_pos = 1234;
  sip.th_pos = 512;
  sip.left_vel = 300;
  sip.right_vel = 320;
  sip.battery_dv = 125;
  sip.flags = kFlagMotorsEnabled;
  sip.sonar_count = static_cast<std::uint8_t>(sonar);
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  buildSip(sip, buf.data(), buf.size(), &n);
  return std::vector<std::uint8_t>(buf.begin(), buf.begin() + n);
}

void BM_ParseSip(benchmark::State& state) {
  const auto bytes = sipBytes(static_cast<int>(state.range(0)), 100);
  Sip sip;
  for (auto _ : state) {
    benchmark::DoNotOptimize(parseSip(bytes.data(), bytes.size(), &sip));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ParseSip)->Arg(0)->Arg(16);

// Framing, checksum, SIP decode and odometry integration for a stream of SIPs read in 64-byte
// chunks, per SIP.
void BM_StreamSipToOdometry(benchmark::State& state) {
  std::vector<std::uint8_t> stream;
  for (int i = 0; i < 64; ++i) {
    const auto one = sipBytes(static_cast<int>(state.range(0)), static_cast<std::uint16_t>(i * 20));
    stream.insert(stream.end(), one.begin(), one.end());
  }
  std::array<std::uint8_t, 2 * kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  OdometryIntegrator integrator(ConversionOptions::p3dxSh());
  core::Odometry odometry;
  std::int64_t sips = 0;
  for (auto _ : state) {
    for (std::size_t pos = 0; pos < stream.size();) {
      pos += parser.append(stream.data() + pos, std::min<std::size_t>(64, stream.size() - pos));
      PacketView packet;
      while (parser.next(&packet)) {
        Sip sip;
        if (parseSip(packet.data, packet.size, &sip) == CodecStatus::kOk) {
          integrator.update(sip, &odometry);
          ++sips;
        }
      }
    }
    benchmark::DoNotOptimize(odometry);
  }
  state.SetItemsProcessed(sips);
}
BENCHMARK(BM_StreamSipToOdometry)->Arg(0)->Arg(16);

void BM_EncodeVelRvel(benchmark::State& state) {
  std::array<std::uint8_t, 16> buf{};
  std::size_t n = 0;
  for (auto _ : state) {
    encodeIntCommand(kVel, 300, buf.data(), buf.size(), &n);
    encodeIntCommand(kRVel, -20, buf.data(), buf.size(), &n);
    benchmark::DoNotOptimize(buf);
  }
}
BENCHMARK(BM_EncodeVelRvel);

}  // namespace
}  // namespace deltamap::hal::p2os

BENCHMARK_MAIN();
