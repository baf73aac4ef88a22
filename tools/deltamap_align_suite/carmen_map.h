#pragma once

#include <string>

#include "core/grid/occupancy_grid.h"
#include "core/types/status.h"

namespace deltamap::tools::align_suite {

// The map of a real building from a CARMEN log, made by the project's pose-graph map builder
// from the log's own (corrected) poses, without odometry noise — what `deltamap-replay
// --build-map LOG --out DIR` writes. This is the only place the alignment suite depends on the
// builder's API (tools/deltamap_replay/replay.h); re-point it here when the builder moves.
core::Result<core::ProbabilityGrid> buildMapFromCarmenLog(const std::string& log_path,
                                                          double resolution_m);

}  // namespace deltamap::tools::align_suite
