deltamap_library(deltamap_hal_interfaces
  SOURCES steady_clock.cpp
  PUBLIC_DEPS deltamap_core_types)
