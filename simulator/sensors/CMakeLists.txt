# The laser model ray-casts with core/grid; it is built once core/grid provides its library.
set(_sources encoder_model.cpp)
set(_deps deltamap_core_types deltamap_core_common)
if(TARGET deltamap_core_grid)
  list(APPEND _sources laser_model.cpp)
  list(APPEND _deps deltamap_core_grid)
endif()
deltamap_library(deltamap_simulator_sensors
  SOURCES ${_sources}
  PUBLIC_DEPS ${_deps})
