deltamap_library(deltamap_core_alignment
  SOURCES point_to_line_icp.cpp correlative_matcher.cpp scan_graph_aligner.cpp delta_map_renderer.cpp
  PUBLIC_DEPS deltamap_core_matching deltamap_core_scan deltamap_core_grid deltamap_core_types deltamap_core_common
              Ceres::ceres Eigen3::Eigen)
