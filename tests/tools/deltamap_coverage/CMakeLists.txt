deltamap_test(coverage_tool_test
  SOURCES coverage_tool_test.cpp
  DEPS deltamap_tools_coverage
  LABELS tools coverage)
