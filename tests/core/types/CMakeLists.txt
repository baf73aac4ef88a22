deltamap_test(core_types_test SOURCES types_test.cpp DEPS deltamap_core_types deltamap_core_common
  LABELS core threads)
