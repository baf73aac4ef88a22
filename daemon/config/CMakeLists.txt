# daemon/config: YAML → validated options structs (core never sees YAML). Also used by the
# batch simulator, which hosts the same pipeline.
deltamap_library(deltamap_daemon_config
  SOURCES option_reader.cpp delta_mapper_config.cpp
  PUBLIC_DEPS deltamap_core_delta_mapper yaml-cpp)
