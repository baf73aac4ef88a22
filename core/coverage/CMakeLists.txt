# core/coverage: the paper's coverage strategy (§4): time-map skeleton goals (Zhang–Suen),
# wavefront planning, path following with reactive avoidance, and the coverage motion that joins
# them to the auction.
deltamap_library(deltamap_core_coverage
  SOURCES thinning.cpp wavefront_planner.cpp coverage_goals.cpp path_follower.cpp
          coverage_motion.cpp
  PUBLIC_DEPS deltamap_core_auction deltamap_core_grid deltamap_core_types deltamap_core_common
              ${OpenCV_LIBS})
