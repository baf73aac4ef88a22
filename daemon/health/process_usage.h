#pragma once

#include <cstdint>

namespace deltamap::daemon {

// CPU time and resident memory of this process, read without allocating (getrusage,
// /proc/self/statm into a stack buffer).
struct ProcessUsage {
  std::int64_t cpu_us = 0;  // user + system CPU time since the process started
  std::int64_t rss_kb = 0;  // resident set size now
};

// Reads the current usage (rss_kb 0 when /proc is not available).
ProcessUsage readProcessUsage();

// CPU load over an interval as a per-mille of one core (1000 = one core busy), from two
// readings and the wall-clock time between them.
std::int64_t cpuPermille(const ProcessUsage& before, const ProcessUsage& after,
                         std::int64_t wall_us);

}  // namespace deltamap::daemon
