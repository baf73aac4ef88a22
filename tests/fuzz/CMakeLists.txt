# libFuzzer targets: every *_fuzz.cpp here becomes one (needs clang; DELTAMAP_BUILD_FUZZ=ON).
# A target named <part>_..._fuzz links the first of deltamap_hal_<part>, deltamap_daemon_<part>,
# deltamap_simulator_<part>, deltamap_tools_<part> that exists, else the deltamap_hal umbrella. Shared bodies
# (<name>_fuzz_body.h) are also replayed deterministically by tests/fuzz_replay.
# scripts/run-fuzzers.sh builds and runs them all.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DELTAMAP_BUILD_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++)")
endif()
file(GLOB _fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
set(DELTAMAP_FUZZ_TARGETS "")
foreach(src ${_fuzz_sources})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX MATCH "^[a-z0-9]+" part ${name})
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${DELTAMAP_WARNING_FLAGS} -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set(_lib deltamap_hal)
  foreach(module hal daemon simulator tools)
    if(TARGET deltamap_${module}_${part})
      set(_lib deltamap_${module}_${part})
      break()
    endif()
  endforeach()
  target_link_libraries(${name} PRIVATE ${_lib})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  list(APPEND DELTAMAP_FUZZ_TARGETS ${name})
endforeach()
add_custom_target(fuzzers DEPENDS ${DELTAMAP_FUZZ_TARGETS})
