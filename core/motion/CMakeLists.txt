# core/motion: motion policies shared by the daemon and the simulator (pure, no clock).
deltamap_library(deltamap_core_motion
  SOURCES wander_policy.cpp
  PUBLIC_DEPS deltamap_core_types)
