# deltamap_hal_files: map file I/O — ROS map_server maps (YAML + PGM/PNG) and PNG pictures.
set(_deltamap_hal_files_deps deltamap_core_types yaml-cpp ${OpenCV_LIBS})
# The time-map picture needs the grid library (TimeMap::value); headers alone suffice for the rest.
if(TARGET deltamap_core_grid)
  list(APPEND _deltamap_hal_files_deps deltamap_core_grid)
endif()
deltamap_library(deltamap_hal_files
  SOURCES file_io.cpp pgm_codec.cpp png_codec.cpp ros_map.cpp map_png.cpp
  PUBLIC_DEPS ${_deltamap_hal_files_deps})
