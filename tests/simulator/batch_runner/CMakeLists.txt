deltamap_test(batch_runner_test SOURCES batch_runner_test.cpp
  DEPS deltamap_simulator_batch_runner yaml-cpp)
deltamap_test(coverage_link_test SOURCES coverage_link_test.cpp
  DEPS deltamap_simulator_batch_runner yaml-cpp
  LABELS simulator coverage)
