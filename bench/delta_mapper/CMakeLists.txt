deltamap_executable(bench_delta_mapper
  SOURCES delta_mapper_bench.cpp
  DEPS deltamap_core_delta_mapper deltamap_simulator_world deltamap_simulator_sensors
       benchmark::benchmark)
set_target_properties(bench_delta_mapper PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                      ${PROJECT_BINARY_DIR}/bench/delta_mapper)
