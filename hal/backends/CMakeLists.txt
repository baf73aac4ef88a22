# hal/backends: opens the devices a configuration names (serial or LCM-served).
deltamap_library(deltamap_hal_backends
  SOURCES backends.cpp
  PUBLIC_DEPS deltamap_hal_lms200 deltamap_hal_p2os deltamap_hal_serial deltamap_hal_lcm
              deltamap_hal_interfaces)
