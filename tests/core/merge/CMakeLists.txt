deltamap_test(hough_spectrum_test
  SOURCES hough_spectrum_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge)
deltamap_test(map_aligner_test
  SOURCES map_aligner_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge)
deltamap_test(map_aligner_acceptance_test
  SOURCES map_aligner_acceptance_test.cpp
  DEPS deltamap_core_merge
  LABELS core merge
  TIMEOUT 300)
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
