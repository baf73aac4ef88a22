// deltamap-p2os-emulator: an emulated Pioneer P3-DX (P2OS/ARCOS) on a pty, so deltamap-base
// and deltamapd can be tried without a robot. The slave is published as a symlink (--link).

#include <signal.h>
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include "hal/interfaces/clock.h"
#include "hal/serial/pty.h"
#include "simulator/devices/p2os_emulator.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;

void onSignal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{"deltamap-p2os-emulator: an emulated Pioneer P2OS/ARCOS base on a pty"};
  std::string link_path;
  sim::P2osEmulatorOptions options;
  int sip_cycle_ms = 100;
  int watchdog_ms = 2000;
  app.add_option("--link", link_path, "symlink to create for the pty slave (e.g. /tmp/pioneer)")
      ->required();
  app.add_option("--name", options.name, "robot name reported at SYNC2");
  app.add_option("--subclass", options.subclass, "robot subclass (p3dx-sh or p3dx)");
  app.add_option("--sip-cycle-ms", sip_cycle_ms, "SIP period")->check(CLI::Range(1, 1000));
  app.add_option("--watchdog-ms", watchdog_ms, "watchdog time")->check(CLI::Range(1, 60000));
  app.add_option("--baud", options.initial_baud, "power-on HOST line rate")
      ->check(CLI::IsMember({9600, 19200, 38400, 57600, 115200}));
  CLI11_PARSE(app, argc, argv);
  options.sip_cycle_us = sip_cycle_ms * 1000LL;
  options.watchdog_us = watchdog_ms * 1000LL;
  if (!hal::p2os::ConversionOptions::forRobot(options.robot_class, options.subclass,
                                              &options.conversion)) {
    std::fprintf(stderr, "deltamap-p2os-emulator: unknown subclass %s\n", options.subclass.c_str());
    return 1;
  }

  auto device = hal::PtyDevice::create();
  if (!device.isOk()) {
    std::fprintf(stderr, "deltamap-p2os-emulator: %s\n", device.status().message().c_str());
    return 1;
  }
  const core::Status linked = (*device)->linkSlave(link_path);
  if (!linked.isOk()) {
    std::fprintf(stderr, "deltamap-p2os-emulator: cannot link %s: %s\n", link_path.c_str(),
                 linked.message().c_str());
    return 1;
  }
  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  hal::SteadyClock clock;
  sim::IdealDiffDriveModel model;
  sim::P2osEmulator emulator(device->get(), &clock, &model, options);
  const core::Status started = emulator.start();
  if (!started.isOk()) {
    std::fprintf(stderr, "deltamap-p2os-emulator: %s\n", started.message().c_str());
    return 1;
  }
  std::printf("P2OS emulator \"%s\" on %s (link %s), try: deltamap-base --port %s\n",
              options.name.c_str(), (*device)->slavePath().c_str(), link_path.c_str(),
              link_path.c_str());
  std::fflush(stdout);
  while (g_stop == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  emulator.stop();
  const sim::P2osEmulatorCounters c = emulator.counters();
  std::fprintf(stderr,
               "deltamap-p2os-emulator: %llu packets received, %llu SIPs sent, %llu sessions\n",
               static_cast<unsigned long long>(c.packets_received),
               static_cast<unsigned long long>(c.sips_sent),
               static_cast<unsigned long long>(c.sessions_opened));
  return 0;
}
