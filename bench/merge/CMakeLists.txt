# bench_merge: MapAligner (local with prior / global), mergeDeltaMap, TeamMerge on 700 x 700, and
# the alignment suite's trials on the real willow office (read at run time from shared data).
add_executable(bench_merge merge_bench.cpp)
target_compile_options(bench_merge PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(bench_merge PRIVATE deltamap_core_merge deltamap_tools_align_suite
  benchmark::benchmark)
target_compile_definitions(bench_merge PRIVATE
  DELTAMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
