deltamap_library(deltamap_core_matching
  SOURCES likelihood_field.cpp ceres_scan_matcher.cpp pose_tracker.cpp
  PUBLIC_DEPS deltamap_core_grid deltamap_core_types deltamap_core_common Ceres::ceres Eigen3::Eigen)
