deltamap_test(tools_deltamap_replay_test SOURCES replay_test.cpp
  DEPS deltamap_tools_replay deltamap_simulator_world deltamap_simulator_sensors
       deltamap_core_grid deltamap_hal_carmen
  LABELS tools)
add_dependencies(tools_deltamap_replay_test deltamap_replay)
