# deltamap-coverage: the paper's Fig. 3 from a time-map, the auction's evaluation against the
# Hungarian optimum, and the coverage-versus-wander comparison of two deltamap-sim runs.
deltamap_library(deltamap_tools_coverage
  SOURCES auction_eval.cpp
  PUBLIC_DEPS deltamap_core_auction deltamap_core_coverage)
