set(_hal_files_test_sources pgm_codec_test.cpp ros_map_test.cpp)
# The PNG pictures link TimeMap from the grid library.
if(TARGET deltamap_core_grid)
  list(APPEND _hal_files_test_sources map_png_test.cpp)
endif()
deltamap_test(hal_files_test SOURCES ${_hal_files_test_sources}
  DEPS deltamap_hal_files ${OpenCV_LIBS})
