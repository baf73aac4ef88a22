deltamap_test(core_slam_test
  SOURCES trajectory_evaluation_test.cpp branch_and_bound_matcher_test.cpp
          pose_graph_map_builder_test.cpp
  DEPS deltamap_core_slam deltamap_core_grid
  LABELS core)
# Whole mapping runs through synthetic worlds: seconds each in Release, too slow for the
# sanitizer passes.
deltamap_test(core_slam_scenarios_test
  SOURCES pose_graph_map_builder_scenarios_test.cpp
  DEPS deltamap_core_slam deltamap_core_grid
  LABELS core slow)
