# tests/team: multi-process tests of the team over real LCM UDP multicast between processes, each
# robot in its own network namespace (veth + bridge in the test's private namespace), loss
# injected with nftables (tests/team/netns_team.h). Labelled "team" and "integration" (they run
# built programs, so the sanitizer passes leave them out); they skip when the machine cannot
# make namespaces.
deltamap_library(deltamap_test_team_harness
  SOURCES netns_team.cpp
  PUBLIC_DEPS deltamap_core_types)
add_executable(team_lcm_probe lcm_probe.cpp)
target_compile_options(team_lcm_probe PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(team_lcm_probe PRIVATE PkgConfig::LCM)
set_target_properties(team_lcm_probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
deltamap_test(netns_team_test
  SOURCES netns_team_test.cpp
  DEPS deltamap_test_team_harness
  LABELS team integration
  TIMEOUT 300)
add_dependencies(netns_team_test team_lcm_probe)
# The team itself: deltamap-world + three deltamapd + deltamap-view's monitor.
deltamap_library(deltamap_test_team_run
  SOURCES team_run.cpp
  PUBLIC_DEPS deltamap_test_team_harness deltamap_tools_view deltamap_simulator_batch_runner
              deltamap_hal_files)
target_compile_definitions(deltamap_test_team_run PRIVATE
  DELTAMAP_BINARY_DIR="${PROJECT_BINARY_DIR}")
deltamap_test(team_test
  SOURCES team_test.cpp
  DEPS deltamap_test_team_run yaml-cpp
  LABELS team integration slow
  TIMEOUT 900)
add_dependencies(team_test deltamap-world deltamapd team_lcm_probe)
