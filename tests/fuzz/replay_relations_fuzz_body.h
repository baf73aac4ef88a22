#pragma once

// One fuzz iteration over the benchmark-relations line parser of deltamap-replay, shared by the
// libFuzzer target (tests/fuzz/replay_relations_fuzz.cpp) and the deterministic replay
// (tests/fuzz_replay): any line is skipped, refused with a message, or parses to finite times
// and a finite relative pose with the angle wrapped. Aborts (DELTAMAP_CHECK) otherwise.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/common/check.h"
#include "tools/deltamap_replay/replay.h"

namespace deltamap::tools {

inline void fuzzRelationLine(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  TimedRelation relation;
  const core::Status status = parseRelationLine(line, &relation);
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.code() == core::StatusCode::kNotFound ||
                   status.code() == core::StatusCode::kInvalidArgument);
    DELTAMAP_CHECK(!status.message().empty());
    return;
  }
  DELTAMAP_CHECK(std::isfinite(relation.t1_s) && std::isfinite(relation.t2_s));
  DELTAMAP_CHECK(relation.relative.isFinite());
  DELTAMAP_CHECK(std::abs(relation.relative.theta_rad) <= M_PI + 1e-12);
}

}  // namespace deltamap::tools
