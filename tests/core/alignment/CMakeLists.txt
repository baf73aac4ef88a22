deltamap_test(alignment_test
  SOURCES alignment_test.cpp
  DEPS deltamap_core_alignment deltamap_core_scan deltamap_core_matching deltamap_core_grid
  LABELS core)
