deltamap_test(tools_deltamap_map_test SOURCES deltamap_map_test.cpp DEPS ${OpenCV_LIBS})
add_dependencies(tools_deltamap_map_test deltamap_map)
