deltamap_test(core_scan_test SOURCES scan_store_test.cpp change_detector_test.cpp
  DEPS deltamap_core_scan)
