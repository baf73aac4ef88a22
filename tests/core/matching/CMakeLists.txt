deltamap_test(matching_test
  SOURCES matching_test.cpp
  DEPS deltamap_core_matching deltamap_core_grid
  LABELS core)
