deltamap_test(hough_spectrum_test
  SOURCES hough_spectrum_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge)
deltamap_test(map_aligner_test
  SOURCES map_aligner_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge)
# 260 alignments: ~20 s CPU in Release; the timeout leaves room for sanitizer builds.
deltamap_test(map_aligner_acceptance_test
  SOURCES map_aligner_acceptance_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge slow
  TIMEOUT 900)
deltamap_test(delta_merge_test
  SOURCES delta_merge_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge)
deltamap_test(team_merge_test
  SOURCES team_merge_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge)
deltamap_test(map_aligner_real_map_test
  SOURCES map_aligner_real_map_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge
  TIMEOUT 300)
if(TARGET deltamap_test_support)
  deltamap_test(merge_allocation_test
    SOURCES merge_allocation_test.cpp
    DEPS deltamap_core_merge deltamap_test_support
    LABELS core merge)
endif()
