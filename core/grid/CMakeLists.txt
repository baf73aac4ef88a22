deltamap_library(deltamap_core_grid
  SOURCES occupancy_grid.cpp time_map.cpp ray_tracer.cpp scan_insertion.cpp acceptance_index.cpp
  PUBLIC_DEPS deltamap_core_types deltamap_core_common)
