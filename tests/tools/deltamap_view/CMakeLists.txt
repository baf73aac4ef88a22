deltamap_test(deltamap_view_test SOURCES deltamap_view_test.cpp
  DEPS deltamap_tools_view
  LABELS tools)
