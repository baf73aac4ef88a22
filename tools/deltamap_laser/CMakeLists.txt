deltamap_executable(deltamap-laser
  SOURCES deltamap_laser_main.cpp
  DEPS deltamap_hal_lms200 deltamap_hal_serial deltamap_simulator_devices CLI11::CLI11)
deltamap_executable(deltamap-lms200-emulator
  SOURCES lms200_emulator_main.cpp
  DEPS deltamap_simulator_devices CLI11::CLI11)
