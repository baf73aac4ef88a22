#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/types/status.h"
#include "core/types/time.h"
#include "simulator/sensors/sim_random.h"

namespace deltamap::sim {

// Delay and loss of one directed link.
struct LinkOptions {
  double latency_s = 0.005;  // mean one-way delay
  double jitter_s = 0.002;   // uniform extra delay in [0, jitter]
  double loss_probability = 0.0;
  core::Status validate() const;
};

struct SimNetworkOptions {
  LinkOptions default_link;
  std::size_t max_message_bytes = 65507;  // one UDP datagram
  std::size_t max_pending_per_robot = 4096;
  core::Status validate() const;
};

// A message as delivered to its receiver, with the channel it was published on (LCM channel
// names such as "DELTAMAP_TILES"; empty for opaque point-to-point bytes).
struct NetworkMessage {
  core::TimestampUs deliver_us = 0;
  int from = -1;
  int to = -1;
  std::string channel;
  std::vector<std::uint8_t> bytes;
};

// Counters of the simulated network.
struct NetworkStats {
  std::uint64_t sent = 0;
  std::uint64_t delivered = 0;
  std::uint64_t lost = 0;        // dropped by the loss model
  std::uint64_t overflowed = 0;  // receiver queue full or message too large
};

// In-process simulated network: byte messages (with their channel) between robot ids with
// per-link latency, jitter and loss drawn from a seed. broadcast() has multicast semantics: one
// copy per other robot, each subject to its link's loss and delay (as UDP multicast on one
// segment: a copy lost on one link may reach another). A link never reorders (jitter delays a
// message, but never past one sent later on the same link); delivery order is by (delivery
// time, send order), so runs are deterministic.
class SimNetwork {
 public:
  SimNetwork(const SimNetworkOptions& options, int robot_count, std::uint64_t seed);

  // Overrides the options of the directed link from → to.
  void setLink(int from, int to, const LinkOptions& link);
  // Sends to one robot; returns false when the message was lost or refused.
  bool send(int from, int to, const std::uint8_t* data, std::size_t size, core::TimestampUs now_us);
  bool send(int from, int to, const char* channel, const std::uint8_t* data, std::size_t size,
            core::TimestampUs now_us);
  // Sends to every other robot; returns how many copies were queued.
  int broadcast(int from, const std::uint8_t* data, std::size_t size, core::TimestampUs now_us);
  int broadcast(int from, const char* channel, const std::uint8_t* data, std::size_t size,
                core::TimestampUs now_us);
  // Moves every message for `to` due at or before now_us into *out (cleared first), in order.
  void receive(int to, core::TimestampUs now_us, std::vector<NetworkMessage>* out);
  std::size_t pending(int to) const { return queues_[to].size(); }
  const NetworkStats& stats() const { return stats_; }
  int robotCount() const { return static_cast<int>(queues_.size()); }

 private:
  const LinkOptions& link(int from, int to) const;

  SimNetworkOptions options_;
  SimRandom random_;
  std::map<std::pair<int, int>, LinkOptions> links_;
  std::vector<std::map<std::pair<core::TimestampUs, std::uint64_t>, NetworkMessage>> queues_;
  std::vector<core::TimestampUs> last_deliver_us_;  // per directed link (from * n + to)
  std::uint64_t sequence_ = 0;
  NetworkStats stats_;
};

}  // namespace deltamap::sim
