#include "simulator/sim_hal/sim_network.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::sim {

core::Status LinkOptions::validate() const {
  if (!std::isfinite(latency_s) || latency_s < 0.0 || !std::isfinite(jitter_s) || jitter_s < 0.0) {
    return core::invalidArgument("network: latency_s and jitter_s must be >= 0");
  }
  if (!std::isfinite(loss_probability) || loss_probability < 0.0 || loss_probability > 1.0) {
    return core::invalidArgument("network.loss_probability: must be in [0, 1]");
  }
  return core::Status::ok();
}

core::Status SimNetworkOptions::validate() const {
  core::Status s = default_link.validate();
  if (!s) return s;
  if (max_message_bytes == 0 || max_pending_per_robot == 0) {
    return core::invalidArgument("network: size limits must be > 0");
  }
  return core::Status::ok();
}

SimNetwork::SimNetwork(const SimNetworkOptions& options, int robot_count, std::uint64_t seed)
    : options_(options),
      random_(seed ^ 0x4e7u),
      queues_(robot_count),
      last_deliver_us_(
          static_cast<std::size_t>(robot_count) * static_cast<std::size_t>(robot_count), 0) {
  DELTAMAP_CHECK(options.validate().isOk());
  DELTAMAP_CHECK(robot_count >= 0);
}

void SimNetwork::setLink(int from, int to, const LinkOptions& link) { links_[{from, to}] = link; }

const LinkOptions& SimNetwork::link(int from, int to) const {
  auto it = links_.find({from, to});
  return it == links_.end() ? options_.default_link : it->second;
}

bool SimNetwork::send(int from, int to, const std::uint8_t* data, std::size_t size,
                      core::TimestampUs now_us) {
  return send(from, to, "", data, size, now_us);
}

bool SimNetwork::send(int from, int to, const char* channel, const std::uint8_t* data,
                      std::size_t size, core::TimestampUs now_us) {
  if (to < 0 || to >= robotCount() || from < 0 || from >= robotCount()) {
    ++stats_.overflowed;
    return false;
  }
  ++stats_.sent;
  const LinkOptions& l = link(from, to);
  // Draw both numbers every time so one link's loss does not shift another link's delays.
  const double u_loss = random_.uniform();
  const double u_jitter = random_.uniform();
  if (u_loss < l.loss_probability) {
    ++stats_.lost;
    return false;
  }
  if (size > options_.max_message_bytes || queues_[to].size() >= options_.max_pending_per_robot) {
    ++stats_.overflowed;
    return false;
  }
  NetworkMessage m;
  core::TimestampUs& last = last_deliver_us_[static_cast<std::size_t>(from * robotCount() + to)];
  m.deliver_us = std::max(last, now_us + core::secondsToUs(l.latency_s + l.jitter_s * u_jitter));
  last = m.deliver_us;
  m.from = from;
  m.to = to;
  m.channel = channel != nullptr ? channel : "";
  m.bytes.assign(data, data + size);
  const core::TimestampUs key_time = m.deliver_us;
  queues_[to].emplace(std::make_pair(key_time, sequence_++), std::move(m));
  return true;
}

int SimNetwork::broadcast(int from, const std::uint8_t* data, std::size_t size,
                          core::TimestampUs now_us) {
  return broadcast(from, "", data, size, now_us);
}

int SimNetwork::broadcast(int from, const char* channel, const std::uint8_t* data, std::size_t size,
                          core::TimestampUs now_us) {
  int queued = 0;
  for (int to = 0; to < robotCount(); ++to) {
    if (to != from && send(from, to, channel, data, size, now_us)) ++queued;
  }
  return queued;
}

void SimNetwork::receive(int to, core::TimestampUs now_us, std::vector<NetworkMessage>* out) {
  out->clear();
  if (to < 0 || to >= robotCount()) return;
  auto& q = queues_[to];
  while (!q.empty() && q.begin()->first.first <= now_us) {
    out->push_back(std::move(q.begin()->second));
    q.erase(q.begin());
    ++stats_.delivered;
  }
}

}  // namespace deltamap::sim
