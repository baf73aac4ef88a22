#pragma once

#include <lcm/lcm-cpp.hpp>

#include <unistd.h>
#include <atomic>
#include <string>
#include <thread>

#include "deltamap/laser_scan_t.hpp"
#include "deltamap/odometry_t.hpp"
#include "deltamap/sim_clock_t.hpp"
#include "deltamap/velocity_command_t.hpp"
#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/conversions.h"
#include "tests/daemon/support/fake_world.h"

namespace deltamap::daemon::testing {

// Serves a FakeWorld's robot over LCM as the simulator's world server does (SIM_CLOCK,
// SIM_R<id>_SCAN, SIM_R<id>_ODOM out; SIM_R<id>_CMD_VEL in), one scan period of simulated
// time per step and `wall_step_us` of real time between steps. For in-process daemon tests
// on memq:// (the daemon's own LCM thread dispatches the command subscription).
class FakeWorldServer {
 public:
  FakeWorldServer(::lcm::LCM* lcm, FakeWorld* world, int robot_id, std::int64_t wall_step_us)
      : lcm_(lcm), world_(world), robot_id_(robot_id), wall_step_us_(wall_step_us) {
    hal::reserveMessage(&scan_message_);
    command_ = lcm_subscribe(
        lcm_->getUnderlyingLCM(),
        hal::simRobotChannel(hal::kDefaultSimPrefix, robot_id, hal::kSimCmdVel).c_str(),
        &FakeWorldServer::onCommand, this);
    thread_ = std::thread([this] { run(); });
  }
  ~FakeWorldServer() { stop(); }
  void stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  // Unsubscribes the command channel: call once the daemon's LCM thread stopped (or before
  // the LCM instance goes).
  void unsubscribe() {
    if (command_ != nullptr) lcm_unsubscribe(lcm_->getUnderlyingLCM(), command_);
    command_ = nullptr;
  }
  void pause(bool paused) { paused_.store(paused); }
  std::uint64_t commandsReceived() const { return commands_.load(); }
  std::uint64_t steps() const { return steps_.load(); }

 private:
  static void onCommand(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* self = static_cast<FakeWorldServer*>(user);
    deltamap::velocity_command_t m;
    if (!hal::checkedDecode(rbuf->data, rbuf->data_size, &m).isOk()) return;
    if (m.target_id != self->robot_id_) return;
    self->commands_.fetch_add(1);
    if (m.v_mps == 0.0 && m.w_radps == 0.0) {
      self->world_->base()->stop();
    } else {
      self->world_->base()->command(m.v_mps, m.w_radps);
    }
  }

  void run() {
    const std::string prefix = hal::kDefaultSimPrefix;
    const std::string scan_channel = hal::simRobotChannel(prefix, robot_id_, hal::kSimScan);
    const std::string odom_channel = hal::simRobotChannel(prefix, robot_id_, hal::kSimOdom);
    const std::string clock_channel = hal::simClockChannel(prefix);
    std::int64_t seq = 0;
    while (!stop_.load()) {
      usleep(static_cast<useconds_t>(wall_step_us_));
      if (paused_.load()) continue;
      core::Scan scan;
      if (!world_->laser()->next(&scan, 0).isOk()) {
        publishClock(clock_channel, seq);
        ++seq;
        continue;
      }
      publishClock(clock_channel, seq);
      core::Odometry odometry;
      while (world_->base()->next(&odometry, 0).isOk()) {
        hal::BaseStatus status = world_->base()->status();
        hal::odometryToMessage(odometry, status, &odometry_message_);
        odometry_message_.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
        odometry_message_.header.sender_id = robot_id_;
        odometry_message_.header.seq = odom_seq_++;
        publish(odom_channel, odometry_message_);
      }
      hal::scanToMessage(scan, &scan_message_);
      scan_message_.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
      scan_message_.header.sender_id = robot_id_;
      scan_message_.header.seq = seq;
      publish(scan_channel, scan_message_);
      ++seq;
      steps_.fetch_add(1);
    }
  }
  void publishClock(const std::string& channel, std::int64_t seq) {
    deltamap::sim_clock_t m{};
    m.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
    m.header.sender_id = deltamap::header_t::WORLD_SERVER_ID;
    m.header.seq = seq;
    m.header.stamp_us = world_->now();
    m.sim_time_us = world_->now();
    m.real_time_factor = 1.0f;
    m.paused = false;
    publish(channel, m);
  }
  template <typename T>
  void publish(const std::string& channel, const T& message) {
    const int size = message.encode(buffer_, 0, sizeof(buffer_));
    if (size > 0) lcm_publish(lcm_->getUnderlyingLCM(), channel.c_str(), buffer_, size);
  }

  ::lcm::LCM* lcm_;
  FakeWorld* world_;
  const int robot_id_;
  const std::int64_t wall_step_us_;
  deltamap::laser_scan_t scan_message_{};
  deltamap::odometry_t odometry_message_{};
  std::int64_t odom_seq_ = 0;
  std::uint8_t buffer_[4096];
  lcm_subscription_t* command_ = nullptr;
  std::atomic<bool> stop_{false}, paused_{false};
  std::atomic<std::uint64_t> commands_{0}, steps_{0};
  std::thread thread_;
};

}  // namespace deltamap::daemon::testing
