deltamap_library(deltamap_simulator_world
  SOURCES layout.cpp world.cpp forklift.cpp
  PUBLIC_DEPS deltamap_core_types
  DEPS yaml-cpp)
