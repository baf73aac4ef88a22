#pragma once

#include <cstdint>

namespace deltamap::core {

// A point in time in microseconds on the local clock of one robot (no common time base is
// needed between robots: only local differences enter the algorithms, paper §3).
using TimestampUs = std::int64_t;

constexpr double usToSeconds(TimestampUs us) { return static_cast<double>(us) * 1e-6; }
constexpr TimestampUs secondsToUs(double s) { return static_cast<TimestampUs>(s * 1e6); }

}  // namespace deltamap::core
