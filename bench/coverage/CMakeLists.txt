# bench_coverage: goal extraction, wavefront, bids and the auction against the Hungarian optimum
# on the 700 x 700 Fig. 4 world.
add_executable(bench_coverage coverage_bench.cpp)
target_compile_options(bench_coverage PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_compile_definitions(bench_coverage PRIVATE DELTAMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(bench_coverage PRIVATE deltamap_core_coverage deltamap_core_auction
                      deltamap_tools_coverage deltamap_simulator_world benchmark::benchmark)
