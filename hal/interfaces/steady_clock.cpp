#include <time.h>

#include <cerrno>

#include "hal/interfaces/clock.h"

namespace deltamap::hal {

core::TimestampUs SteadyClock::now() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<core::TimestampUs>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

void SteadyClock::sleepUntil(core::TimestampUs t) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t / 1000000);
  ts.tv_nsec = static_cast<long>((t % 1000000) * 1000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace deltamap::hal
