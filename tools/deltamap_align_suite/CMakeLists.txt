# deltamap-align-suite: the real-map alignment suite (issue #13). The generator and judge are a
# library so the tests run a slice of the same suite.
deltamap_library(deltamap_tools_align_suite
  SOURCES generator.cpp suite.cpp carmen_map.cpp
  PUBLIC_DEPS deltamap_core_merge deltamap_hal_files
  DEPS deltamap_tools_replay deltamap_hal_carmen)
deltamap_executable(deltamap_align_suite
  SOURCES main.cpp
  DEPS deltamap_tools_align_suite deltamap_hal_files CLI11::CLI11)
set_target_properties(deltamap_align_suite PROPERTIES OUTPUT_NAME deltamap-align-suite)
target_compile_definitions(deltamap_align_suite PRIVATE
  DELTAMAP_DEFAULT_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
