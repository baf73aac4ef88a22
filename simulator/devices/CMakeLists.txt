# Byte-for-byte device emulators on ptys (the real drivers run against them unchanged).
set(_devices_sources lms200_emulator.cpp)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/p2os_emulator.cpp)
  list(APPEND _devices_sources p2os_emulator.cpp)
endif()
set(_devices_deps deltamap_hal_lms200 deltamap_hal_serial deltamap_hal_interfaces
  deltamap_core_types Threads::Threads)
if(TARGET deltamap_hal_p2os)
  list(APPEND _devices_deps deltamap_hal_p2os)
endif()
deltamap_library(deltamap_simulator_devices
  SOURCES ${_devices_sources}
  PUBLIC_DEPS ${_devices_deps})
