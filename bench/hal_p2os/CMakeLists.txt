# bench_hal_p2os: CPU per SIP (decode alone; framing + decode + odometry), command encoding.
add_executable(bench_hal_p2os p2os_bench.cpp)
target_compile_options(bench_hal_p2os PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(bench_hal_p2os PRIVATE deltamap_hal_p2os benchmark::benchmark)
