# deltamap-base (P2OS odometry/status/drive tool) and deltamap-p2os-emulator (a pty robot).
include(${CMAKE_CURRENT_SOURCE_DIR}/p2os_emulator_target.cmake)
deltamap_p2os_emulator_target()
deltamap_executable(deltamap-base
  SOURCES deltamap_base_main.cpp
  DEPS deltamap_hal_p2os deltamap_hal_serial CLI11::CLI11 Threads::Threads)
deltamap_executable(deltamap-p2os-emulator
  SOURCES p2os_emulator_main.cpp
  DEPS ${DELTAMAP_P2OS_EMULATOR_TARGET} deltamap_hal_serial CLI11::CLI11 Threads::Threads)
