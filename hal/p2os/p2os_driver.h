#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "core/types/scan.h"
#include "core/types/status.h"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/mobile_base.h"
#include "hal/interfaces/serial_port.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_odometry.h"
#include "hal/p2os/p2os_stream_parser.h"

namespace deltamap::hal {

// Settings of the P2OS driver; times in microseconds, defaults per spec §B4/§B9.
struct P2osDriverOptions {
  p2os::ConversionOptions conversion;  // used as is unless conversion_from_robot picks a row
  bool conversion_from_robot = true;   // choose p3dx / p3dx-sh factors from the SYNC2 reply
  bool use_vel2 = false;               // wheel speeds via VEL2 instead of VEL + RVEL
  p2os::Vel2Style vel2_style = p2os::Vel2Style::kAria;
  bool request_config = true;  // ask for a CONFIGpac after OPEN (optional reply)
  int switch_to_baud = 0;      // after connecting, HOSTBAUD to this rate if the robot allows
  std::int64_t sync_reply_timeout_us = 500000;  // per SYNC echo
  int sync_attempts = 8;                        // SYNC packets sent per connection attempt
  // SYNC packets per other line rate tried when the connect rate gets no answer (a robot left
  // at a HOSTBAUD rate by a killed client); 0 disables probing.
  int probe_attempts = 3;
  std::int64_t close_wait_us = 400000;  // after CLOSE to a robot still open (P2OS-ros: 400 ms)
  std::int64_t config_timeout_us = 1000000;
  std::int64_t keepalive_period_us = 500000;  // re-send the command or PULSE (ARIA: 500 ms)
  std::int64_t link_timeout_us = 2000000;     // no valid packet for this long -> reconnect
  std::int64_t reconnect_backoff_min_us = 100000;
  std::int64_t reconnect_backoff_max_us = 5000000;
  std::int64_t command_spacing_us = 4000;  // MAN-AROS: about one command every 3-5 ms
  std::int64_t poll_slice_us = 10000;      // reader wake-up period (bounds command latency)
  double max_v_mps = 2.2;                  // commands are clamped to these (P3-DX maxima)
  double max_w_radps = 8.7;

  // Ok when every period is positive and consistent (keep-alive inside the link timeout).
  core::Status validate() const;
};

// Detailed health counters of the P2OS driver (beyond hal::BaseStats).
struct P2osCounters {
  std::uint64_t sips = 0;
  std::uint64_t sip_errors = 0;             // checksum-valid SIPs that failed to decode
  std::uint64_t other_packets = 0;          // valid packets of other types while connected
  std::uint64_t session_losses = 0;         // SYNC echoes while connected: the robot had reset
  std::uint64_t discontinuities = 0;        // odometry re-anchored on an implausible step
  std::uint64_t stale_sessions_closed = 0;  // CLOSE sent to a robot still open
  std::uint64_t sync_timeouts = 0;
  std::uint64_t out_of_sequence = 0;
  std::uint64_t baud_probes = 0;  // handshakes tried at another line rate
  std::uint64_t baud_switches = 0;
  std::uint64_t baud_switch_failures = 0;
  std::uint64_t keepalives = 0;
  std::uint64_t commands_sent = 0;
  std::uint64_t write_errors = 0;
  std::uint64_t odometry_dropped = 0;  // oldest samples overwritten, consumer too slow
  std::uint64_t skipped_bytes = 0;
};

// MobileBase over a Pioneer P2OS/ARCOS controller on a SerialPort (spec Part B).
//
// Threading: start() runs the handshake on the caller's thread, then a reader thread owns the
// port: it parses SIPs into odometry (handed over through a fixed 64-sample ring under a mutex
// that drops the oldest sample when full), sends pending commands, feeds the watchdog every
// keepalive_period_us, and reconnects with exponential backoff after link_timeout_us of
// silence. All public methods are thread-safe; a sample is returned by next() once.
class P2osDriver final : public MobileBase {
 public:
  // port and clock must outlive the driver.
  P2osDriver(SerialPort* port, Clock* clock, const P2osDriverOptions& options);
  ~P2osDriver() override;
  P2osDriver(const P2osDriver&) = delete;
  P2osDriver& operator=(const P2osDriver&) = delete;

  // Connects (SYNC0/1/2, OPEN, CONFIG, ENABLE 1) and starts the reader thread; kUnavailable
  // with a one-line message when the robot does not answer.
  core::Status start();
  // Stops the reader thread, then sends STOP, ENABLE 0 and CLOSE if connected. Idempotent.
  void shutdown();

  core::Status next(core::Odometry* odometry, std::int64_t timeout_us) override;
  BaseStatus status() const override;
  core::Status command(double v_mps, double w_radps) override;
  core::Status stop() override;
  BaseStats stats() const override;

  // Detailed health counters (snapshot).
  P2osCounters counters() const;
  // Name, class and subclass from the last SYNC2 reply.
  p2os::RobotIdentity identity() const;
  // The last CONFIGpac, if one arrived (false otherwise).
  bool config(p2os::ConfigPac* out) const;
  // The conversion factors in use.
  p2os::ConversionOptions conversion() const;
  // For diagnostics and tests: while paused nothing is transmitted (keep-alive included), so
  // the robot's watchdog fires; SIPs are still read. Commands resume when unpaused.
  void pauseTransmit(bool paused) { transmit_paused_.store(paused); }

 private:
  enum class LinkState { kDisconnected, kConnected };
  struct SetPoint {
    double v_mps = 0.0;
    double w_radps = 0.0;
    bool stop = false;  // send STOP rather than velocities
  };

  core::Status connect();
  core::Status handshake(int attempts, p2os::RobotIdentity* identity);
  bool waitPacket(core::TimestampUs deadline, p2os::PacketView* packet);
  bool readSome(std::int64_t timeout_us);
  bool sendCommand(std::uint8_t command);
  bool sendInt(std::uint8_t command, int value);
  bool sendPacket(const std::uint8_t* data, std::size_t size);
  bool sendSetPoint(const SetPoint& set_point);
  // Processes one packet while connected; false when it shows the session is gone.
  bool handlePacket(const p2os::PacketView& packet);
  void run();
  void markDisconnected();
  void sleepFor(std::int64_t us);

  SerialPort* port_;
  Clock* clock_;
  P2osDriverOptions options_;

  // Reader-thread state (also used by start()/shutdown() while the thread is not running).
  std::array<std::uint8_t, 2 * p2os::kMaxPacketBytes> rx_buffer_{};
  p2os::StreamParser parser_;
  p2os::OdometryIntegrator integrator_;
  LinkState link_ = LinkState::kDisconnected;
  core::TimestampUs last_packet_us_ = 0;
  core::TimestampUs last_send_us_ = 0;
  core::TimestampUs next_reconnect_us_ = 0;
  std::int64_t backoff_us_ = 0;
  bool port_vanished_ = false;
  int connect_baud_ = 0;  // the port's rate at start(): every (re)connect begins there

  std::thread thread_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> running_{false};
  std::atomic<bool> transmit_paused_{false};

  // Commands from any thread.
  mutable std::mutex command_mutex_;
  SetPoint set_point_;
  bool set_point_dirty_ = false;

  // Odometry hand-over: a fixed ring under a mutex that overwrites the oldest sample when the
  // consumer falls behind (so next() never hands out stale odometry after a stall).
  static constexpr std::size_t kOdometryRing = 64;
  std::array<core::Odometry, kOdometryRing> odometry_ring_{};
  std::size_t odometry_head_ = 0;   // next slot to write
  std::size_t odometry_count_ = 0;  // unread samples
  std::mutex odometry_mutex_;
  std::condition_variable odometry_cv_;

  // Status, identity and counters.
  mutable std::mutex state_mutex_;
  BaseStatus status_;
  BaseStats stats_;
  P2osCounters counters_;
  p2os::StreamCounters parser_counters_;  // snapshot taken by the reader thread
  p2os::RobotIdentity identity_;
  p2os::ConfigPac config_;
  bool have_config_ = false;
  p2os::ConversionOptions conversion_;
};

}  // namespace deltamap::hal
