# Helpers so every component is declared the same way.

# The shared real data (CARMEN logs, ROS maps) that tests read at run time: ../shared beside the
# source tree, or elsewhere for a worktree (-DDELTAMAP_SHARED_DIR=/work/shared).
set(DELTAMAP_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH
    "folder holding data/carmen and data/maps, read by tests at run time")

# deltamap_library(NAME SOURCES a.cpp ... [DEPS target ...] [PUBLIC_DEPS target ...])
# A static library of our own code with the project's warning flags.
function(deltamap_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PUBLIC_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${DELTAMAP_WARNING_FLAGS})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_DEPS} ${ARG_DEPS})
  set_property(GLOBAL APPEND PROPERTY DELTAMAP_ALL_LIBRARIES ${name})
endfunction()

# deltamap_executable(NAME SOURCES ... DEPS ...)
function(deltamap_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${DELTAMAP_WARNING_FLAGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endfunction()

# deltamap_test(NAME SOURCES ... DEPS ... [LABELS l ...] [TIMEOUT s])
# A GoogleTest binary registered with CTest, one CTest entry per TEST().
function(deltamap_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${DELTAMAP_WARNING_FLAGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    DELTAMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DELTAMAP_SHARED_DIR="${DELTAMAP_SHARED_DIR}"
    DELTAMAP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  # gtest_discover_tests cannot pass a list property, so the labels travel as one label
  # joined by ':' ("hal:threads"); `ctest -L threads` matches it (labels are regexes).
  string(JOIN ":" labels ${ARG_LABELS})
  gtest_discover_tests(${name}
    DISCOVERY_MODE PRE_TEST
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${labels}")
endfunction()

# Includes <dir>/<part>/CMakeLists.txt for each part. A part named here that does not exist is
# a configuration error (STYLE.md habit 11), never silently skipped.
macro(deltamap_add_parts)
  foreach(part ${ARGN})
    if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
      message(FATAL_ERROR "${CMAKE_CURRENT_SOURCE_DIR}: part '${part}' is listed but "
              "${part}/CMakeLists.txt does not exist")
    endif()
    add_subdirectory(${part})
  endforeach()
endmacro()

# deltamap_umbrella(NAME PREFIX): an INTERFACE target linking every library whose name starts
# with PREFIX (the module target, e.g. deltamap_core over deltamap_core_*).
function(deltamap_umbrella name prefix)
  add_library(${name} INTERFACE)
  get_property(libs GLOBAL PROPERTY DELTAMAP_ALL_LIBRARIES)
  foreach(lib ${libs})
    string(FIND "${lib}" "${prefix}" pos)
    if(pos EQUAL 0)
      target_link_libraries(${name} INTERFACE ${lib})
    endif()
  endforeach()
endfunction()
