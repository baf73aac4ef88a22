deltamap_test(core_grid_test
  SOURCES occupancy_grid_test.cpp time_map_test.cpp ray_tracer_test.cpp scan_insertion_test.cpp
          acceptance_index_test.cpp
  DEPS deltamap_core_grid)
