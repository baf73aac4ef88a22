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
# Each test runs a whole team (four processes at a multiple of real time): they hold one
# resource lock so two never compete for the cores at once (deltamap_test's registration, plus
# RESOURCE_LOCK). About 4 minutes in all.
add_executable(team_test team_test.cpp)
target_compile_options(team_test PRIVATE ${DELTAMAP_WARNING_FLAGS})
target_link_libraries(team_test PRIVATE deltamap_test_team_run yaml-cpp GTest::gtest GTest::gmock
                                        GTest::gtest_main)
target_compile_definitions(team_test PRIVATE
  DELTAMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DELTAMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  DELTAMAP_BINARY_DIR="${PROJECT_BINARY_DIR}")
set_target_properties(team_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
gtest_discover_tests(team_test
  DISCOVERY_MODE PRE_TEST
  PROPERTIES TIMEOUT 900 LABELS "team:integration:slow" RESOURCE_LOCK deltamap_team)
add_dependencies(team_test deltamap-world deltamapd team_lcm_probe)
# docs/operators-guide.md's configuration reference matches `deltamapd --print-config`.
add_test(NAME OperatorsGuide.ConfigReferenceIsCurrent
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/config-reference.sh ${PROJECT_BINARY_DIR} --check)
set_tests_properties(OperatorsGuide.ConfigReferenceIsCurrent PROPERTIES
  LABELS "docs:integration" TIMEOUT 60)
