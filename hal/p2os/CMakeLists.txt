deltamap_library(deltamap_hal_p2os
  SOURCES p2os_codec.cpp p2os_stream_parser.cpp p2os_odometry.cpp p2os_driver.cpp
  PUBLIC_DEPS deltamap_hal_interfaces deltamap_core_types deltamap_core_common Threads::Threads)
