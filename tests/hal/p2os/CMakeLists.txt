deltamap_test(hal_p2os_test
  SOURCES p2os_codec_test.cpp p2os_stream_parser_test.cpp p2os_odometry_test.cpp
          p2os_stream_fuzz_test.cpp p2os_driver_test.cpp
  DEPS deltamap_hal_p2os Threads::Threads
  LABELS hal threads)
# Replaces global operator new to count allocations: its own binary.
deltamap_test(hal_p2os_allocation_test
  SOURCES p2os_allocation_test.cpp
  DEPS deltamap_hal_p2os Threads::Threads)
