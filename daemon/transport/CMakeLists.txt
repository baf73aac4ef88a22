# daemon/transport: the LCM thread (team channels in, the loop's messages out) with bounded
# lock-free rings between it and the real-time loop.
deltamap_library(deltamap_daemon_transport
  SOURCES lcm_transport.cpp
  PUBLIC_DEPS deltamap_core_common deltamap_core_types deltamap_lcmtypes Threads::Threads)
