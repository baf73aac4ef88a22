# daemon/config: YAML → validated options structs (core never sees YAML). Also used by the
# batch simulator, which hosts the same pipeline.
deltamap_library(deltamap_daemon_config
  SOURCES option_reader.cpp delta_mapper_config.cpp
  PUBLIC_DEPS deltamap_core_delta_mapper yaml-cpp)
# The HAL section is separate so the simulator does not pull the device drivers in.
deltamap_library(deltamap_daemon_hal_config
  SOURCES hal_config.cpp
  PUBLIC_DEPS deltamap_daemon_config deltamap_hal_backends)
# The whole deltamapd configuration (robot, map, LCM, HAL, mapping, motion, loop, persistence).
deltamap_library(deltamap_daemon_daemon_config
  SOURCES daemon_config.cpp
  PUBLIC_DEPS deltamap_daemon_hal_config deltamap_core_motion deltamap_core_coverage
              deltamap_daemon_exchange)
