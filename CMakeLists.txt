cmake_minimum_required(VERSION 3.20)
project(deltamap VERSION 0.1.0 LANGUAGES C CXX)

# deltamap: keeps a robot team's occupancy-grid maps up to date in changing warehouses.
# Module targets: deltamap_core, deltamap_hal, deltamap_lcmtypes, deltamap_simulator,
# deltamap_daemon (each an umbrella over the module's component libraries).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(DELTAMAP_SANITIZER "none" CACHE STRING "Sanitizer build: none, address (ASan+UBSan), thread (TSan)")
set_property(CACHE DELTAMAP_SANITIZER PROPERTY STRINGS none address thread)
option(DELTAMAP_WERROR "Treat warnings as errors" ON)
option(DELTAMAP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DELTAMAP_BUILD_BENCH "Build the benchmarks" ON)
option(DELTAMAP_BUILD_FUZZ "Build libFuzzer targets (needs clang)" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(DeltamapHelpers)

# Warnings apply to our code only (generated LCM code gets its own, milder set).
set(DELTAMAP_WARNING_FLAGS -Wall -Wextra -Wpedantic)
if(DELTAMAP_WERROR)
  list(APPEND DELTAMAP_WARNING_FLAGS -Werror)
endif()

if(DELTAMAP_SANITIZER STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(DELTAMAP_SANITIZER STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
elseif(NOT DELTAMAP_SANITIZER STREQUAL "none")
  message(FATAL_ERROR "DELTAMAP_SANITIZER must be none, address or thread")
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs ximgproc)
find_package(Ceres REQUIRED)
find_package(SUNDIALS REQUIRED COMPONENTS cvode nvecserial)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
# The lcm-gen that belongs to the liblcm we link: the one installed beside it (its pkg-config
# prefix) comes first, so another lcm-gen earlier on PATH (Python's `lcm` wheel ships 1.5, whose
# generated headers do not compile against Debian's liblcm 1.3.1) is not picked up. Its version
# must equal the library's; -DLCM_GEN=/path overrides the search, not the check.
pkg_get_variable(LCM_PREFIX lcm prefix)
find_program(LCM_GEN lcm-gen HINTS ${LCM_PREFIX}/bin NO_DEFAULT_PATH)
find_program(LCM_GEN lcm-gen REQUIRED)
execute_process(COMMAND ${LCM_GEN} --version OUTPUT_VARIABLE _lcm_gen_version_out
                ERROR_VARIABLE _lcm_gen_version_out RESULT_VARIABLE _lcm_gen_rc)
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" LCM_GEN_VERSION "${_lcm_gen_version_out}")
if(NOT LCM_GEN_VERSION STREQUAL LCM_VERSION)
  message(FATAL_ERROR "lcm-gen ${LCM_GEN} is version '${LCM_GEN_VERSION}' but liblcm is "
          "${LCM_VERSION}: their generated code is not compatible. Use the lcm-gen of the same "
          "release (Debian: /usr/bin/lcm-gen from liblcm-bin), e.g. -DLCM_GEN=/usr/bin/lcm-gen")
endif()
message(STATUS "lcm-gen ${LCM_GEN_VERSION}: ${LCM_GEN}")
find_package(Java COMPONENTS Development)

if(DELTAMAP_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  include(GoogleTest)
endif()

include_directories(${CMAKE_CURRENT_SOURCE_DIR})

add_subdirectory(core)
add_subdirectory(lcmtypes)
add_subdirectory(hal)
add_subdirectory(simulator)
add_subdirectory(daemon)
add_subdirectory(tools)
if(DELTAMAP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(DELTAMAP_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(DELTAMAP_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
# Install rules and the Debian package (CPack): `make package`.
add_subdirectory(packaging)
