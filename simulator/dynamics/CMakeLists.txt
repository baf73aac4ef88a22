deltamap_library(deltamap_simulator_dynamics
  SOURCES diff_drive.cpp
  PUBLIC_DEPS deltamap_core_types deltamap_core_common
  DEPS SUNDIALS::cvode SUNDIALS::nvecserial)
