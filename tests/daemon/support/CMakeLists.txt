# Helpers of the daemon tests: per-thread allocation counting, temp folders.
deltamap_library(deltamap_test_daemon_support SOURCES thread_allocation_counter.cpp)
