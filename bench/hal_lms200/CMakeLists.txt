# bench_hal_lms200: driver scans/s versus the emulator at 38400 / 500000 baud, CPU per scan.
add_executable(bench_hal_lms200 lms200_bench.cpp)
target_compile_options(bench_hal_lms200 PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(bench_hal_lms200 PRIVATE deltamap_hal_lms200 deltamap_hal_serial
  deltamap_simulator_devices benchmark::benchmark)
