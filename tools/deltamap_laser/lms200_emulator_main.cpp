// deltamap-lms200-emulator: an emulated SICK LMS200 on a pty, for trying tools without hardware.
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>

#include "hal/interfaces/clock.h"
#include "simulator/devices/lms200_emulator.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{"Emulates a SICK LMS200 on a pseudo-terminal (room scene with a pillar)."};
  std::string link;
  double power_on_delay_s = 0.0;
  double flip = 0.0;
  double drop = 0.0;
  unsigned seed = 1;
  app.add_option("--link", link, "path of a symlink to the pty slave (e.g. /tmp/ttyLMS)")
      ->required();
  app.add_option("--power-on-delay", power_on_delay_s, "seconds deaf after start (real: ~30)");
  app.add_option("--flip", flip, "probability per telegram of a flipped bit")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--drop", drop, "probability per telegram of a lost byte")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--seed", seed, "fault randomness seed");
  CLI11_PARSE(app, argc, argv);

  hal::SteadyClock clock;
  sim::RoomRangeSource scene(6.0, 2.0, 3.0, 4.0);
  sim::Lms200EmulatorOptions options;
  options.power_on_delay_us = static_cast<std::int64_t>(power_on_delay_s * 1e6);
  options.seed = seed;
  auto emulator = sim::Lms200Emulator::create(&clock, &scene, options);
  if (!emulator.isOk()) {
    std::fprintf(stderr, "deltamap-lms200-emulator: %s\n", emulator.status().message().c_str());
    return 1;
  }
  if (core::Status linked = (*emulator)->linkSlave(link); !linked.isOk()) {
    std::fprintf(stderr, "deltamap-lms200-emulator: %s\n", linked.message().c_str());
    return 1;
  }
  sim::Lms200Faults faults;
  faults.flip_probability = flip;
  faults.drop_probability = drop;
  (*emulator)->setFaults(faults);
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  (*emulator)->start();
  std::printf("LMS200 emulator on %s (link %s); Ctrl-C to stop\n", (*emulator)->slavePath().c_str(),
              link.c_str());
  std::fflush(stdout);
  while (!g_stop) usleep(100000);
  (*emulator)->stop();
  const sim::Lms200EmulatorStats s = (*emulator)->stats();
  std::fprintf(stderr, "deltamap-lms200-emulator: %llu requests, %llu scans sent, %llu dropped\n",
               static_cast<unsigned long long>(s.requests),
               static_cast<unsigned long long>(s.scans_sent),
               static_cast<unsigned long long>(s.scans_dropped));
  return 0;
}
