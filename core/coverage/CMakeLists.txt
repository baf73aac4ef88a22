# core/coverage: the paper's coverage strategy (§4): time-map skeleton goals (Zhang–Suen),
# wavefront planning, path following with reactive avoidance.
deltamap_library(deltamap_core_coverage
  SOURCES thinning.cpp wavefront_planner.cpp coverage_goals.cpp path_follower.cpp
  PUBLIC_DEPS deltamap_core_grid deltamap_core_types deltamap_core_common ${OpenCV_LIBS})
