deltamap_library(deltamap_core_types
  SOURCES status.cpp grid_geometry.cpp
  PUBLIC_DEPS Eigen3::Eigen)
