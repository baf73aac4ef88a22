deltamap_library(deltamap_core_slam
  SOURCES trajectory_evaluation.cpp branch_and_bound_matcher.cpp pose_graph_map_builder.cpp
  PUBLIC_DEPS deltamap_core_alignment deltamap_core_grid deltamap_core_types deltamap_core_common
              Ceres::ceres Eigen3::Eigen)
