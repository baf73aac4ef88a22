deltamap_test(world_test SOURCES world_test.cpp DEPS deltamap_simulator_world yaml-cpp)
deltamap_test(forklift_body_test SOURCES forklift_body_test.cpp
  DEPS deltamap_simulator_world yaml-cpp)
deltamap_test(layout_generator_test SOURCES layout_generator_test.cpp
  DEPS deltamap_simulator_world yaml-cpp)
