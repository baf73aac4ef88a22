# daemon/exchange: the map exchange protocol engine (MapExchange: dispatch, anti-entropy,
# refusals) and the passive mirror for tools (MapMirror). Transport-agnostic: bytes in, bytes
# out, time as arguments; the daemon and deltamap-sim drive the same code.
deltamap_library(deltamap_daemon_exchange
  SOURCES exchange_types.cpp exchange_config.cpp map_exchange.cpp map_mirror.cpp
  PUBLIC_DEPS deltamap_core_delta_mapper deltamap_daemon_config
  DEPS deltamap_hal_lcm)
