deltamap_test(world_test SOURCES world_test.cpp DEPS deltamap_simulator_world yaml-cpp)
