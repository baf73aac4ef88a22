// deltamap-laser: reads scans from a SICK LMS200 and prints one line per scan (or CSV ranges).
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include "hal/interfaces/clock.h"
#include "hal/lms200/lms200_driver.h"
#include "hal/serial/termios_port.h"
#include "simulator/devices/lms200_emulator.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{"Reads scans from a SICK LMS200 laser and prints them."};
  std::string port_path;
  int baud = 38400;
  double resolution_deg = 1.0;
  int angle_deg = 0;
  std::string units = "mm";
  long count = 0;
  bool csv = false;
  double wait_s = 10.0;
  bool emulate = false;
  app.add_option("--port", port_path, "serial device of the laser, e.g. /dev/ttyUSB0");
  app.add_option("--baud", baud, "line rate to run at: 9600, 19200, 38400 or 500000")
      ->capture_default_str();
  app.add_option("--resolution", resolution_deg, "angular resolution in degrees: 1, 0.5, 0.25")
      ->capture_default_str();
  app.add_option("--angle", angle_deg,
                 "field of view in degrees: 180 or 100 (default 180, 100 "
                 "for 0.25)");
  app.add_option("--units", units, "range unit the laser reports: mm (8 m) or cm (80 m)")
      ->check(CLI::IsMember({"mm", "cm"}))
      ->capture_default_str();
  app.add_option("--count", count, "scans to read (0: until Ctrl-C)")->capture_default_str();
  app.add_flag("--csv", csv, "print stamp and all ranges (m, nan for no return) per scan");
  app.add_option("--wait", wait_s, "seconds to keep trying at start-up (35 after power-on)")
      ->capture_default_str();
  app.add_flag("--emulate", emulate, "talk to a built-in LMS200 emulator (demo, no hardware)")
      ->group("");
  CLI11_PARSE(app, argc, argv);

  if (port_path.empty() && !emulate) {
    std::fprintf(stderr, "deltamap-laser: --port is required (or --emulate for a demo)\n");
    return 2;
  }
  hal::Lms200Options options;
  options.baud = baud;
  options.resolution_cdeg = static_cast<int>(resolution_deg * 100.0 + 0.5);
  options.angle_deg = angle_deg != 0 ? angle_deg : (options.resolution_cdeg == 25 ? 100 : 180);
  options.unit = units == "cm" ? hal::lms200::Unit::kCm : hal::lms200::Unit::kMm;
  options.startup_timeout_us = static_cast<std::int64_t>(wait_s * 1e6);
  if (core::Status valid = options.validate(); !valid.isOk()) {
    std::fprintf(stderr, "deltamap-laser: %s\n", valid.message().c_str());
    return 2;
  }

  hal::SteadyClock clock;
  std::unique_ptr<sim::RoomRangeSource> scene;
  std::unique_ptr<sim::Lms200Emulator> emulator;
  if (emulate) {
    scene = std::make_unique<sim::RoomRangeSource>(6.0, 2.0, 3.0, 4.0);
    auto created = sim::Lms200Emulator::create(&clock, scene.get(), {});
    if (!created.isOk()) {
      std::fprintf(stderr, "deltamap-laser: %s\n", created.status().message().c_str());
      return 1;
    }
    emulator = std::move(created).value();
    emulator->start();
    port_path = emulator->slavePath();
  }

  auto port = hal::TermiosSerialPort::open(port_path, 9600);
  if (!port.isOk()) {
    std::fprintf(stderr, "deltamap-laser: %s\n", port.status().message().c_str());
    return 1;
  }
  auto driver = hal::Lms200Driver::create(port->get(), &clock, options);
  if (!driver.isOk()) {
    std::fprintf(stderr, "deltamap-laser: %s\n", driver.status().message().c_str());
    return 2;
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  if (core::Status started = (*driver)->start(); !started.isOk()) {
    std::fprintf(stderr, "deltamap-laser: no LMS200 on %s: %s\n", port_path.c_str(),
                 started.message().c_str());
    return 1;
  }

  long printed = 0;
  core::Scan scan;
  core::TimestampUs first_stamp_us = -1;
  while (!g_stop && (count == 0 || printed < count)) {
    const core::Status status = (*driver)->next(&scan, 500000);
    if (!status.isOk()) continue;
    if (first_stamp_us < 0) first_stamp_us = scan.stamp_us;
    const double t_s = core::usToSeconds(scan.stamp_us - first_stamp_us);
    if (csv) {
      std::printf("%lld", static_cast<long long>(scan.stamp_us));
      for (int i = 0; i < scan.beam_count; ++i) {
        if (scan.flags[i] == core::kBeamOk) {
          std::printf(",%.3f", scan.ranges_m[i]);
        } else {
          std::printf(",nan");
        }
      }
      std::printf("\n");
    } else {
      int invalid = 0;
      double min_m = 0.0;
      double max_m = 0.0;
      bool any = false;
      for (int i = 0; i < scan.beam_count; ++i) {
        if (scan.flags[i] != core::kBeamOk) {
          ++invalid;
          continue;
        }
        const double r = scan.ranges_m[i];
        min_m = any ? std::min(min_m, r) : r;
        max_m = any ? std::max(max_m, r) : r;
        any = true;
      }
      std::printf("t=%.3f s beams=%d min=%.3f m max=%.3f m invalid=%d\n", t_s, scan.beam_count,
                  min_m, max_m, invalid);
    }
    std::fflush(stdout);
    ++printed;
  }
  const hal::LaserStats s = (*driver)->stats();
  (*driver)->stop();
  std::fprintf(stderr,
               "deltamap-laser: %llu scans, %llu crc errors, %llu framing errors, %llu timeouts, "
               "%llu re-initialisations\n",
               static_cast<unsigned long long>(s.scans),
               static_cast<unsigned long long>(s.crc_errors),
               static_cast<unsigned long long>(s.framing_errors),
               static_cast<unsigned long long>(s.timeouts),
               static_cast<unsigned long long>(s.reinitialisations));
  return 0;
}
