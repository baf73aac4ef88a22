deltamap_library(deltamap_core_delta_mapper
  SOURCES dirty_tiles.cpp local_delta_mapping.cpp delta_mapper.cpp
  PUBLIC_DEPS deltamap_core_alignment deltamap_core_merge deltamap_core_matching
              deltamap_core_scan deltamap_core_grid deltamap_core_types deltamap_core_common)
