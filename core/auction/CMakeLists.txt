# core/auction: the distributed auction of coverage goals (paper §4.1) as pure state machines
# with timeouts, and the Hungarian method as the optimal centralised baseline.
deltamap_library(deltamap_core_auction
  SOURCES hungarian.cpp auction_agent.cpp
  PUBLIC_DEPS deltamap_core_types deltamap_core_common)
