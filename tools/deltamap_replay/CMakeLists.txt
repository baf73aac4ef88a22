deltamap_library(deltamap_tools_replay
  SOURCES replay.cpp map_builder_config.cpp
  PUBLIC_DEPS deltamap_hal_carmen deltamap_core_delta_mapper deltamap_core_slam
              deltamap_daemon_config)
deltamap_executable(deltamap_replay
  SOURCES main.cpp
  DEPS deltamap_tools_replay deltamap_daemon_config deltamap_hal_files CLI11::CLI11)
set_target_properties(deltamap_replay PROPERTIES OUTPUT_NAME deltamap-replay)
