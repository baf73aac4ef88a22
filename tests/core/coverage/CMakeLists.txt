deltamap_test(core_coverage_test
  SOURCES coverage_test.cpp
  DEPS deltamap_core_coverage deltamap_test_support ${OpenCV_LIBS}
  LABELS core coverage)
