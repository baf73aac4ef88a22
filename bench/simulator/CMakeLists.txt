# bench_simulator: laser casting, dynamics steps, and 3-robot lockstep runs (sim_speed_up counter).
add_executable(bench_simulator simulator_bench.cpp)
target_compile_options(bench_simulator PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_compile_definitions(bench_simulator PRIVATE DELTAMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(bench_simulator PRIVATE deltamap_simulator_batch_runner benchmark::benchmark)
set_target_properties(bench_simulator PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
