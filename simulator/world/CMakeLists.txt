deltamap_library(deltamap_simulator_world
  SOURCES layout.cpp layout_generator.cpp world.cpp forklift.cpp forklift_planner.cpp
  PUBLIC_DEPS deltamap_core_types
  DEPS yaml-cpp ${OpenCV_LIBS})
