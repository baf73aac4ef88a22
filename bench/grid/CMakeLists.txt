# bench_grid: scan insertion (time-map + occupancy), lazy vs naive decay, expected-range casting.
add_executable(bench_grid grid_bench.cpp)
target_compile_options(bench_grid PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(bench_grid PRIVATE deltamap_core_grid benchmark::benchmark)
