// deltamap-base: talks to a Pioneer P2OS/ARCOS base on a serial port, prints one line of
// odometry and status per SIP, and can drive for a while (--vel/--rvel/--for). SIGINT/SIGTERM
// stop the motors and close the session before exit.

#include <pthread.h>
#include <signal.h>
#include <CLI/CLI.hpp>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include "hal/interfaces/clock.h"
#include "hal/p2os/p2os_driver.h"
#include "hal/serial/termios_port.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;

void onSignal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{"deltamap-base: Pioneer P2OS/ARCOS odometry, status and test drives"};
  std::string port_path;
  int baud = 9600;
  double vel_mps = 0.0;
  double rvel_radps = 0.0;
  double for_s = -1.0;
  double duration_s = -1.0;
  bool use_vel2 = false;
  bool no_config = false;
  int switch_baud = 0;
  int sync_timeout_ms = 500;
  int sync_attempts = 8;
  int probe_attempts = 3;
  app.add_option("--port", port_path, "serial device (e.g. /dev/ttyUSB0 or a pty)")->required();
  app.add_option("--baud", baud, "line rate at connect")
      ->check(CLI::IsMember({9600, 19200, 38400, 57600, 115200}));
  app.add_option("--vel", vel_mps, "forward velocity to drive, m/s");
  app.add_option("--rvel", rvel_radps, "turn rate to drive, rad/s (counter-clockwise +)");
  app.add_option("--for", for_s, "drive for this many seconds, then stop and exit");
  app.add_option("--duration", duration_s, "exit after this many seconds (default: until signal)");
  app.add_flag("--vel2", use_vel2, "drive with VEL2 wheel speeds instead of VEL/RVEL");
  app.add_flag("--no-config", no_config, "do not request the CONFIGpac");
  app.add_option("--switch-baud", switch_baud, "HOSTBAUD to this rate after connecting");
  app.add_option("--sync-timeout-ms", sync_timeout_ms, "wait per SYNC reply")
      ->check(CLI::PositiveNumber);
  app.add_option("--sync-attempts", sync_attempts, "SYNC packets before giving up")
      ->check(CLI::Range(3, 1000));
  app.add_option("--probe-attempts", probe_attempts,
                 "SYNC packets per other baud rate tried when --baud gets no answer (0: none)")
      ->check(CLI::Range(0, 100));
  CLI11_PARSE(app, argc, argv);

  auto port = hal::TermiosSerialPort::open(port_path, baud);
  if (!port.isOk()) {
    std::fprintf(stderr, "deltamap-base: cannot open %s: %s\n", port_path.c_str(),
                 port.status().message().c_str());
    return 1;
  }
  hal::P2osDriverOptions options;
  options.use_vel2 = use_vel2;
  options.request_config = !no_config;
  options.switch_to_baud = switch_baud;
  options.sync_reply_timeout_us = static_cast<std::int64_t>(sync_timeout_ms) * 1000;
  options.sync_attempts = sync_attempts;
  options.probe_attempts = probe_attempts;
  const core::Status valid = options.validate();
  if (!valid.isOk()) {
    std::fprintf(stderr, "deltamap-base: %s\n", valid.message().c_str());
    return 1;
  }

  // Signals go to the main thread only: the driver's reader thread inherits a blocked mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  hal::SteadyClock clock;
  hal::P2osDriver driver(port->get(), &clock, options);
  // Handshake with signals blocked; a signal during it is delivered right after.
  const core::Status started = driver.start();
  pthread_sigmask(SIG_UNBLOCK, &signals, nullptr);
  if (!started.isOk()) {
    std::fprintf(stderr, "deltamap-base: no P2OS robot answers on %s: %s\n", port_path.c_str(),
                 started.message().c_str());
    return 2;
  }
  const hal::p2os::RobotIdentity id = driver.identity();
  std::printf("# robot \"%.*s\" class \"%.*s\" subclass \"%.*s\" on %s at %d baud\n",
              static_cast<int>(id.name.size), id.name.chars.data(),
              static_cast<int>(id.robot_class.size), id.robot_class.chars.data(),
              static_cast<int>(id.subclass.size), id.subclass.chars.data(), port_path.c_str(),
              (*port)->baud());
  std::printf("# t_s x_m y_m theta_rad v_mps w_radps battery_v flags\n");
  std::fflush(stdout);

  const bool drive = vel_mps != 0.0 || rvel_radps != 0.0;
  if (drive) driver.command(vel_mps, rvel_radps);
  const core::TimestampUs t0 = clock.now();
  bool stopped = !drive;
  int exit_code = 0;
  core::TimestampUs last_odometry_us = t0;
  bool reported_silence = false;
  while (g_stop == 0) {
    const double elapsed_s = core::usToSeconds(clock.now() - t0);
    if (!stopped && for_s >= 0.0 && elapsed_s >= for_s) {
      driver.stop();
      stopped = true;
      if (duration_s < 0.0) duration_s = elapsed_s + 0.3;  // let the stop show up in the SIPs
    }
    if (duration_s >= 0.0 && elapsed_s >= duration_s) break;
    core::Odometry odom;
    if (!driver.next(&odom, 100000).isOk()) {
      if (!reported_silence && clock.now() - last_odometry_us > 3000000) {
        std::fprintf(stderr, "deltamap-base: no SIP for 3 s (reconnecting)\n");
        reported_silence = true;
      }
      continue;
    }
    last_odometry_us = clock.now();
    reported_silence = false;
    const hal::BaseStatus st = driver.status();
    std::printf("%.3f %.4f %.4f %.4f %.3f %.3f %.1f %s%s%s%s bumpers=0x%04x\n",
                core::usToSeconds(odom.stamp_us - t0), odom.pose.x_m, odom.pose.y_m,
                odom.pose.theta_rad, odom.v_mps, odom.w_radps, st.battery_v,
                st.motors_enabled ? "M" : "-", st.left_stall ? "L" : "-",
                st.right_stall ? "R" : "-", st.connected ? "C" : "-",
                static_cast<unsigned>(st.bumpers));
    std::fflush(stdout);
  }
  driver.shutdown();
  const hal::BaseStats stats = driver.stats();
  std::fprintf(stderr,
               "deltamap-base: %s; packets %llu, checksum errors %llu, timeouts %llu, "
               "reconnects %llu\n",
               g_stop ? "stopped by signal, motors stopped and session closed"
                      : "done, motors stopped and session closed",
               static_cast<unsigned long long>(stats.packets),
               static_cast<unsigned long long>(stats.checksum_errors),
               static_cast<unsigned long long>(stats.timeouts),
               static_cast<unsigned long long>(stats.reconnects));
  return exit_code;
}
