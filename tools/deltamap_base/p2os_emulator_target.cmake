# Sets DELTAMAP_P2OS_EMULATOR_TARGET to a library holding simulator/devices/p2os_emulator.cpp:
# deltamap_simulator_devices when it lists that file, otherwise a local fallback library (so
# the tool and the HIL tests build before simulator/devices/CMakeLists.txt picks it up).
function(deltamap_p2os_emulator_target)
  set(sources "")
  if(TARGET deltamap_simulator_devices)
    get_target_property(sources deltamap_simulator_devices SOURCES)
    list(FILTER sources INCLUDE REGEX "p2os_emulator")
  endif()
  if(sources)
    set(DELTAMAP_P2OS_EMULATOR_TARGET deltamap_simulator_devices PARENT_SCOPE)
    return()
  endif()
  if(NOT TARGET deltamap_p2os_emulator_fallback)
    add_library(deltamap_p2os_emulator_fallback STATIC
      ${PROJECT_SOURCE_DIR}/simulator/devices/p2os_emulator.cpp)
    target_compile_options(deltamap_p2os_emulator_fallback PRIVATE ${DELTAMAP_WARNING_FLAGS})
    target_include_directories(deltamap_p2os_emulator_fallback PUBLIC ${PROJECT_SOURCE_DIR})
    target_link_libraries(deltamap_p2os_emulator_fallback PUBLIC
      deltamap_hal_p2os deltamap_hal_serial deltamap_core_types Threads::Threads)
  endif()
  set(DELTAMAP_P2OS_EMULATOR_TARGET deltamap_p2os_emulator_fallback PARENT_SCOPE)
endfunction()
