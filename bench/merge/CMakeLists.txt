# bench_merge: MapAligner (local with prior / global), mergeDeltaMap, TeamMerge on 700 x 700.
add_executable(bench_merge merge_bench.cpp)
target_compile_options(bench_merge PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(bench_merge PRIVATE deltamap_core_merge benchmark::benchmark)
