include(${PROJECT_SOURCE_DIR}/tools/deltamap_base/p2os_emulator_target.cmake)
deltamap_p2os_emulator_target()
deltamap_test(hil_p2os_test
  SOURCES p2os_hil_test.cpp p2os_emulator_test.cpp
  DEPS ${DELTAMAP_P2OS_EMULATOR_TARGET} deltamap_hal_p2os deltamap_hal_serial Threads::Threads
  LABELS hil threads
  TIMEOUT 120)
if(TARGET deltamap-base)
  add_dependencies(hil_p2os_test deltamap-base)
endif()
