# bench_matching: per-scan pose tracking (361 beams, 700 x 700 map at 5 cm), likelihood-field
# rebuild / incremental update, one local Δ-mapping of 100 scans (graph alignment + rendering).
add_executable(bench_matching matching_bench.cpp)
target_compile_options(bench_matching PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(bench_matching PRIVATE deltamap_core_alignment deltamap_core_matching
  deltamap_core_grid benchmark::benchmark)
