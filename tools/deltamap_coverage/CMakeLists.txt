# deltamap-coverage: the paper's Fig. 3 from a time-map, the auction's evaluation against the
# Hungarian optimum, and the coverage-versus-wander comparison of deltamap-sim runs.
deltamap_library(deltamap_tools_coverage
  SOURCES auction_eval.cpp figure3.cpp compare_runs.cpp
  PUBLIC_DEPS deltamap_core_auction deltamap_core_coverage CLI11::CLI11 ${OpenCV_LIBS})
deltamap_executable(deltamap_coverage
  SOURCES main.cpp
  DEPS deltamap_tools_coverage deltamap_hal_files deltamap_simulator_world CLI11::CLI11)
set_target_properties(deltamap_coverage PROPERTIES OUTPUT_NAME deltamap-coverage)
