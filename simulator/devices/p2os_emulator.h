#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "hal/interfaces/clock.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_odometry.h"
#include "hal/p2os/p2os_stream_parser.h"
#include "hal/serial/pty.h"

namespace deltamap::sim {

// The motion the emulated Pioneer reports: wheel speeds in, true pose out (the simulator plugs
// its CVODE dynamics in here; IdealDiffDriveModel is the simple stand-in).
class P2osMotionModel {
 public:
  virtual ~P2osMotionModel();
  // Commanded wheel surface speeds, m/s (zero while the motors are off or the watchdog fired).
  virtual void setWheelSpeeds(double left_mps, double right_mps) = 0;
  // Advances the model by dt_s seconds.
  virtual void advance(double dt_s) = 0;
  // True pose in the world frame.
  virtual core::Pose2 pose() const = 0;
  // Actual wheel speeds, m/s.
  virtual void wheelSpeeds(double* left_mps, double* right_mps) const = 0;
  // True when the wheels are stalled (reported in the SIP stall bits).
  virtual bool stalled() const = 0;
};

// Ideal differential drive: wheels reach the commanded speed at once, exact arc integration.
class IdealDiffDriveModel final : public P2osMotionModel {
 public:
  // wheel_separation_m defaults to 2 / DiffConvFactor (0.357 m), so the P2OS velocity
  // formulas of the driver invert it exactly.
  explicit IdealDiffDriveModel(core::Pose2 start = {}, double wheel_separation_m = 2.0 / 5.6);
  void setWheelSpeeds(double left_mps, double right_mps) override;
  void advance(double dt_s) override;
  core::Pose2 pose() const override;
  void wheelSpeeds(double* left_mps, double* right_mps) const override;
  bool stalled() const override;
  // Forces the stall state (tests): a stalled model does not move.
  void setStalled(bool stalled);

 private:
  mutable std::mutex mutex_;
  core::Pose2 pose_;
  double separation_m_;
  double left_mps_ = 0.0;
  double right_mps_ = 0.0;
  bool stalled_ = false;
};

// Settings of the emulated robot; times in microseconds.
struct P2osEmulatorOptions {
  std::string name = "deltamap-sim";
  std::string robot_class = "Pioneer";
  std::string subclass = "p3dx-sh";
  std::int64_t sip_cycle_us = 100000;  // ARCOS SipCycle
  std::int64_t watchdog_us = 2000000;  // ARCOS Watchdog
  int initial_baud = 9600;             // power-on HOST port rate
  bool check_line_rate = true;    // garble traffic when the pty slave's rate differs (HOSTBAUD)
  bool supports_hostbaud = true;  // CONFIGpac ResetBaud = 2
  double battery_v = 12.5;
  int ticks_per_mm = 128;  // ENCODERpac counts
  std::int64_t poll_slice_us = 2000;
  std::uint32_t fault_seed = 1;
  hal::p2os::ConversionOptions conversion;  // robot units of the SIP
};

// Health and activity counters of the emulator.
struct P2osEmulatorCounters {
  std::uint64_t packets_received = 0;
  std::uint64_t checksum_errors = 0;
  std::uint64_t syncs_answered = 0;
  std::uint64_t sessions_opened = 0;
  std::uint64_t sessions_closed = 0;
  std::uint64_t sips_sent = 0;
  std::uint64_t encoder_packets_sent = 0;
  std::uint64_t configs_sent = 0;
  std::uint64_t ignored_commands = 0;  // not valid in the current state
  std::uint64_t watchdog_expiries = 0;
  std::uint64_t bytes_flipped = 0;
  std::uint64_t bytes_dropped = 0;
  std::uint64_t stalls = 0;
  std::uint64_t resets = 0;
  std::uint64_t baud_changes = 0;
  std::uint64_t line_rate_mismatch_bytes = 0;
  std::uint64_t write_shortfalls = 0;  // the slave's input queue was full / nobody listening
};

// One command the emulated robot received, in arrival order.
struct ReceivedCommand {
  core::TimestampUs stamp_us = 0;
  std::uint8_t command = 0;
  bool has_int = false;
  int value = 0;
  bool open = false;  // whether a session was open when it arrived
};

// Byte-for-byte Pioneer P2OS/ARCOS controller on the master side of a pty (spec §B12):
// answers the SYNC handshake, streams SIPs every SipCycle after OPEN, executes VEL / RVEL /
// VEL2 / STOP / ENABLE / SETO / ENCODER / CONFIG / HOSTBAUD, stops the wheels on watchdog
// expiry, and injects faults (flipped bytes, dropped bytes, silence, power-on reset).
// Runs on its own thread; time comes from hal::Clock. Fault and observer calls are thread-safe.
class P2osEmulator {
 public:
  // device, clock and model must outlive the emulator.
  P2osEmulator(hal::PtyDevice* device, hal::Clock* clock, P2osMotionModel* model,
               const P2osEmulatorOptions& options);
  ~P2osEmulator();
  P2osEmulator(const P2osEmulator&) = delete;
  P2osEmulator& operator=(const P2osEmulator&) = delete;

  // Starts the emulator thread in the power-on (un-synced) state.
  core::Status start();
  // Stops the thread (the robot goes silent).
  void stop();

  // Corrupts one random byte (one bit flip) in each of the next `packets` packets sent.
  void flipBytes(int packets);
  // Drops one random byte from each of the next `packets` packets sent.
  void dropBytes(int packets);
  // Sends nothing and hears nothing for duration_us (a loose cable); the session stays open.
  void stall(std::int64_t duration_us);
  // Back to the power-on state: un-synced, motors off, odometry zero at the current pose,
  // initial line rate.
  void resetToPowerOn();

  // True while a session is open (after OPEN, until CLOSE / reset).
  bool isOpen() const;
  // True after ENABLE 1 in the open session.
  bool motorsEnabled() const;
  // True while the watchdog holds the wheels (no client packet for watchdog_us).
  bool watchdogTripped() const;
  // The HOST port rate the emulated controller uses (changed by HOSTBAUD, reset at power-on).
  int hostBaud() const;
  // Pose in the robot's own odometry frame (what the SIP encodes, before 15-bit wrapping).
  core::Pose2 odometryPose() const;
  P2osEmulatorCounters counters() const;
  // Every valid command packet received so far (up to 8192), in arrival order.
  std::vector<ReceivedCommand> receivedCommands() const;

 private:
  enum class SyncState { kUnsynced, kGotSync0, kGotSync1, kSynced, kOpen };

  void run();
  void handlePacket(const hal::p2os::PacketView& packet, core::TimestampUs now);
  void sendPacket(const std::uint8_t* data, std::size_t size);
  void sendSip();
  void applyWheels();
  void advanceModel(core::TimestampUs now);
  void resetLocked();
  bool lineMatches() const;

  hal::PtyDevice* device_;
  hal::Clock* clock_;
  P2osMotionModel* model_;
  P2osEmulatorOptions options_;

  std::thread thread_;
  std::atomic<bool> running_{false};

  // Everything below is guarded by mutex_ (the thread holds it while handling a packet).
  mutable std::mutex mutex_;
  std::array<std::uint8_t, 2 * hal::p2os::kMaxPacketBytes> rx_buffer_{};
  hal::p2os::StreamParser parser_;
  SyncState state_ = SyncState::kUnsynced;
  bool motors_enabled_ = false;
  bool watchdog_tripped_ = false;
  bool wheel_mode_ = false;  // VEL2 last (wheel speeds) vs VEL/RVEL
  double vel_mmps_ = 0.0;
  double rvel_degps_ = 0.0;
  double left_mmps_ = 0.0;
  double right_mmps_ = 0.0;
  int encoder_mode_ = 0;  // 0 off, 1 one packet, >= 2 stream
  int baud_ = 9600;
  int pending_baud_ = 0;
  core::Pose2 T_world_odom_;  // odometry origin in the world
  double left_distance_mm_ = 0.0;
  double right_distance_mm_ = 0.0;
  core::TimestampUs last_packet_us_ = 0;
  core::TimestampUs last_advance_us_ = 0;
  core::TimestampUs next_sip_us_ = 0;
  core::TimestampUs stall_until_us_ = 0;
  int flip_packets_ = 0;
  int drop_packets_ = 0;
  std::mt19937 rng_;
  P2osEmulatorCounters counters_;
  std::vector<ReceivedCommand> received_;
};

}  // namespace deltamap::sim
