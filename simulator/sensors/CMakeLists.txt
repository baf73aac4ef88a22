deltamap_library(deltamap_simulator_sensors
  SOURCES encoder_model.cpp laser_model.cpp wheel_slip.cpp profiles.cpp
  PUBLIC_DEPS deltamap_core_types deltamap_core_common deltamap_core_grid)
