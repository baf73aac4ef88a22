deltamap_test(core_auction_test
  SOURCES auction_test.cpp
  DEPS deltamap_core_auction deltamap_tools_coverage deltamap_test_support
  LABELS core auction)
# 150 instances on the 700 x 700 Fig. 4 world: ~20 s in Release, too slow for the ASan pass.
deltamap_test(core_auction_evaluation_test
  SOURCES auction_evaluation_test.cpp
  DEPS deltamap_core_auction deltamap_tools_coverage deltamap_simulator_world
  LABELS core auction slow
  TIMEOUT 900)
