#include "tools/deltamap_align_suite/carmen_map.h"

#include <utility>
#include <vector>

#include "hal/carmen/carmen_log.h"
#include "tools/deltamap_replay/replay.h"

namespace deltamap::tools::align_suite {

core::Result<core::ProbabilityGrid> buildMapFromCarmenLog(const std::string& log_path,
                                                          double resolution_m) {
  hal::CarmenOptions carmen;  // range_max 50 m, as deltamap-replay
  core::Result<ReplayLog> log = loadReplayLog(log_path, carmen, 0);
  if (!log.isOk()) return log.status();
  const std::vector<core::Pose2> odometry = replayOdometry(*log, 0.0, 0.0, 1);
  BuildMapOptions options;
  options.resolution_m = resolution_m;
  options.T_robot_laser = logLaserMount(*log);
  core::Result<BuiltMap> built = buildMap(*log, odometry, options);
  if (!built.isOk())
    return core::Status(built.status().code(), log_path + ": " + built.status().message());
  return std::move(built->map);
}

}  // namespace deltamap::tools::align_suite
