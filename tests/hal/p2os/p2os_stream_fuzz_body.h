#pragma once

// One fuzz iteration over the P2OS receive path, shared by the libFuzzer target
// (tests/fuzz/p2os_stream_fuzz.cpp) and the deterministic gtest: the stream parser with split
// reads, every decoder on every framed packet, and the odometry integrator on every SIP.
// Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "core/common/check.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_odometry.h"
#include "hal/p2os/p2os_stream_parser.h"

namespace deltamap::hal::p2os {

inline void fuzzP2osStream(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  // The first byte picks the read size (1..32 bytes per append), the rest is the stream.
  const std::size_t chunk = static_cast<std::size_t>(data[0] % 32) + 1;
  ++data;
  --size;
  std::array<std::uint8_t, kMaxPacketBytes + 7> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  OdometryIntegrator integrator(ConversionOptions::p3dxSh());
  std::size_t pos = 0;
  std::uint64_t packets = 0;
  while (pos < size) {
    const std::size_t n = chunk < size - pos ? chunk : size - pos;
    const std::size_t taken = parser.append(data + pos, n);
    pos += taken;
    PacketView packet;
    while (parser.next(&packet)) {
      ++packets;
      DELTAMAP_CHECK(packet.size >= kHeaderBytes + kMinCount && packet.size <= kMaxPacketBytes);
      DELTAMAP_CHECK(validatePacket(packet.data, packet.size) == CodecStatus::kOk);
      Sip sip;
      if (parseSip(packet.data, packet.size, &sip) == CodecStatus::kOk) {
        DELTAMAP_CHECK(sip.sonar_count <= kMaxSonarReadings);
        DELTAMAP_CHECK(sip.x_pos <= 0x7FFF && sip.y_pos <= 0x7FFF);
        core::Odometry odometry;
        integrator.update(sip, &odometry);
        DELTAMAP_CHECK(odometry.pose.isFinite());
        DELTAMAP_CHECK(std::isfinite(odometry.v_mps) && std::isfinite(odometry.w_radps));
        DELTAMAP_CHECK(std::isfinite(sip.batteryVolts()));
      }
      ConfigPac config;
      if (parseConfigPac(packet.data, packet.size, &config) == CodecStatus::kOk) {
        DELTAMAP_CHECK(config.name.size <= kMaxConfigChars);
      }
      RobotIdentity identity;
      if (parseSync2Reply(packet.data, packet.size, &identity) == CodecStatus::kOk) {
        DELTAMAP_CHECK(identity.subclass.size <= kMaxIdentityChars);
      }
      EncoderPac encoder;
      parseEncoderPac(packet.data, packet.size, &encoder);
      CommandView command;
      if (decodeCommand(packet.data, packet.size, &command) == CodecStatus::kOk &&
          command.has_string) {
        DELTAMAP_CHECK(command.text.data() >= reinterpret_cast<const char*>(packet.data));
        DELTAMAP_CHECK(command.text.data() + command.text.size() <=
                       reinterpret_cast<const char*>(packet.data + packet.size));
      }
    }
    if (taken == 0) DELTAMAP_CHECK(false);  // next() must always make room
  }
  DELTAMAP_CHECK(parser.counters().packets == packets);
  // The decoders must also survive unframed input directly.
  Sip sip;
  parseSip(data, size, &sip);
  ConfigPac config;
  parseConfigPac(data, size, &config);
  CommandView command;
  decodeCommand(data, size, &command);
}

}  // namespace deltamap::hal::p2os
