// bench_hal_lms200: LMS200 driver throughput against the pty emulator at real scan rates, and
// CPU time of the parse + decode + convert path per scan.
//
//   bench_hal_lms200 [--lms_duration_s=S] [benchmark flags]
//
// --lms_duration_s sets how long each emulator-to-driver run lasts (default 5 s; the issue
// asks for 60).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "hal/interfaces/clock.h"
#include "hal/lms200/lms200_codec.h"
#include "hal/lms200/lms200_driver.h"
#include "hal/serial/termios_port.h"
#include "simulator/devices/lms200_emulator.h"

namespace {

using namespace deltamap;
namespace lms = hal::lms200;

double g_duration_s = 5.0;

// Parse + decode + convert of one complete scan telegram, fed in 64-byte reads.
void BM_ParseDecodeConvert(benchmark::State& state) {
  const int count = static_cast<int>(state.range(0));
  hal::Lms200Options options;
  options.angle_deg = count == 181 || count == 361 ? 180 : 100;
  options.resolution_cdeg = count == 181 || count == 101 ? 100 : count == 401 ? 25 : 50;
  std::vector<std::uint16_t> values(count);
  for (int i = 0; i < count; ++i) values[i] = static_cast<std::uint16_t>(500 + (i * 37) % 7000);
  std::uint8_t telegram[lms::kMaxTelegramBytes];
  const std::size_t size = lms::buildMeasuredValues(values.data(), count, lms::Unit::kMm, false, 0,
                                                    0x10, telegram, sizeof(telegram));
  std::uint8_t buffer[lms::kMaxTelegramBytes];
  lms::StreamParser parser(buffer, sizeof(buffer), lms::Direction::kFromDevice);
  lms::MeasuredValues decoded;
  core::Scan scan;
  core::TimestampUs t = 0;
  std::int64_t scans = 0;
  for (auto _ : state) {
    for (std::size_t off = 0; off < size;) {
      const std::size_t n = std::min<std::size_t>(64, size - off);
      off += parser.feed(telegram + off, n, t);
      for (auto e = parser.next(); e != lms::StreamParser::Event::kNone; e = parser.next()) {
        if (e != lms::StreamParser::Event::kTelegram) continue;
        if (lms::decodeMeasuredValues(parser.telegram(), 0x00, false, &decoded) ==
            lms::CodecResult::kOk) {
          hal::measuredValuesToScan(decoded, options, t, &scan);
          ++scans;
        }
      }
    }
    t += 13333;
    benchmark::DoNotOptimize(scan.ranges_m[count / 2]);
  }
  state.SetItemsProcessed(scans);
  state.SetBytesProcessed(static_cast<std::int64_t>(size) * state.iterations());
  state.counters["bytes_per_scan"] = static_cast<double>(size);
}
BENCHMARK(BM_ParseDecodeConvert)->Arg(181)->Arg(361)->Arg(401);

// Scans the driver delivers per second from the emulator streaming at its real rate.
void BM_EmulatorToDriver(benchmark::State& state) {
  const int baud = static_cast<int>(state.range(0));
  const int count = static_cast<int>(state.range(1));
  hal::SteadyClock clock;
  sim::RoomRangeSource scene(6.0, 2.0, 3.0, 4.0);
  sim::Lms200EmulatorOptions emulator_options;
  emulator_options.tx_lookahead_us = state.range(2);
  auto emulator = sim::Lms200Emulator::create(&clock, &scene, emulator_options);
  if (!emulator.isOk()) {
    state.SkipWithError(emulator.status().message().c_str());
    return;
  }
  (*emulator)->start();
  auto port = hal::TermiosSerialPort::open((*emulator)->slavePath(), 9600);
  if (!port.isOk()) {
    state.SkipWithError(port.status().message().c_str());
    return;
  }
  hal::Lms200Options options;
  options.baud = baud;
  options.resolution_cdeg = count == 361 ? 50 : 100;
  options.baud_settle_us = 20000;
  auto driver = hal::Lms200Driver::create(port->get(), &clock, options);
  if (!driver.isOk() || !(*driver)->start().isOk()) {
    state.SkipWithError("driver did not start");
    return;
  }
  core::Scan scan;
  const sim::Lms200EmulatorStats before = (*emulator)->stats();
  const std::uint64_t delivered_before = (*driver)->stats().scans;
  const core::TimestampUs start_us = clock.now();
  for (auto _ : state) {
    const core::TimestampUs end_us = start_us + static_cast<core::TimestampUs>(g_duration_s * 1e6);
    while (clock.now() < end_us) (*driver)->next(&scan, 100000);
  }
  const double elapsed_s = core::usToSeconds(clock.now() - start_us);
  const sim::Lms200EmulatorStats after = (*emulator)->stats();
  const hal::LaserStats stats = (*driver)->stats();
  const double bytes = 4 + 1 + 2 + 2.0 * count + 1 + 2;
  state.counters["delivered_hz"] = (stats.scans - delivered_before) / elapsed_s;
  state.counters["emulator_sent_hz"] = (after.scans_sent - before.scans_sent) / elapsed_s;
  state.counters["mirror_hz"] = 75.0 / (count == 361 ? 2 : 1);
  state.counters["line_limit_hz"] = baud / 10.0 / bytes;
  state.counters["crc_errors"] = static_cast<double>(stats.crc_errors);
  state.counters["reinit"] = static_cast<double>(stats.reinitialisations);
  state.counters["bytes_lost"] = static_cast<double>(after.bytes_lost - before.bytes_lost);
  const hal::Lms200DriverStats detailed = (*driver)->detailedStats();
  state.counters["bad_scans"] = static_cast<double>(detailed.bad_scans);
  state.counters["interbyte_timeouts"] = static_cast<double>(detailed.interbyte_timeouts);
  state.counters["duration_s"] = elapsed_s;
  (*driver)->stop();
  (*emulator)->stop();
}
// Args: baud, values per scan, emulator output lookahead (us; 0 = strict byte pacing).
BENCHMARK(BM_EmulatorToDriver)
    ->Args({38400, 181, 0})
    ->Args({38400, 361, 0})
    ->Args({500000, 181, 0})
    ->Args({500000, 361, 0})
    ->Args({38400, 181, 20000})
    ->Args({38400, 361, 20000})
    ->Args({500000, 181, 20000})
    ->Args({500000, 361, 20000})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace

int main(int argc, char** argv) {
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    const char* prefix = "--lms_duration_s=";
    if (std::strncmp(argv[i], prefix, std::strlen(prefix)) == 0) {
      g_duration_s = std::atof(argv[i] + std::strlen(prefix));
    } else {
      args.push_back(argv[i]);
    }
  }
  int count = static_cast<int>(args.size());
  benchmark::Initialize(&count, args.data());
  if (benchmark::ReportUnrecognizedArguments(count, args.data())) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
