deltamap_library(deltamap_core_scan
  SOURCES scan_store.cpp change_detector.cpp
  PUBLIC_DEPS deltamap_core_grid deltamap_core_types)
