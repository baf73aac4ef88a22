deltamap_test(tools_deltamap_replay_test SOURCES replay_test.cpp
  DEPS deltamap_tools_replay deltamap_simulator_world deltamap_simulator_sensors
       deltamap_core_grid deltamap_hal_carmen
  LABELS tools)
add_dependencies(tools_deltamap_replay_test deltamap_replay)
# The map builder on the shared real logs: tens of seconds each in Release.
deltamap_test(tools_deltamap_replay_real_log_test SOURCES replay_real_log_test.cpp
  DEPS deltamap_tools_replay deltamap_hal_carmen
  LABELS tools slow
  TIMEOUT 900)
