deltamap_library(deltamap_hal_lms200
  SOURCES lms200_codec.cpp lms200_driver.cpp
  PUBLIC_DEPS deltamap_hal_serial deltamap_hal_interfaces deltamap_core_types Threads::Threads)
