#pragma once

#include <cstdint>

#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::hal {

// Counters every laser backend keeps (reported as health).
struct LaserStats {
  std::uint64_t scans = 0;
  std::uint64_t crc_errors = 0;
  std::uint64_t framing_errors = 0;  // garbage bytes skipped, truncated telegrams
  std::uint64_t timeouts = 0;
  std::uint64_t reinitialisations = 0;
};

// A 2-D laser rangefinder. next() blocks up to timeout_us for the next complete scan.
class LaserScanner {
 public:
  virtual ~LaserScanner() = default;
  // Fills scan (beam geometry, ranges, flags, stamp) and returns ok, or kTimeout /
  // kUnavailable. Never returns a scan it could not verify.
  virtual core::Status next(core::Scan* scan, std::int64_t timeout_us) = 0;
  virtual LaserStats stats() const = 0;
};

}  // namespace deltamap::hal
