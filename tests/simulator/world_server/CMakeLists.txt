# tests/simulator/world_server: TeamWorld and the world server over memq:// LCM (robot side from
# hal/backends, as a daemon opens it) and over ptys with the real serial drivers.
deltamap_test(world_server_test
  SOURCES world_server_test.cpp
  DEPS deltamap_simulator_world_server deltamap_hal_backends deltamap_test_support
  LABELS simulator world_server hil threads
  TIMEOUT 120)
# The process test runs bin/deltamap-world (inside a private network namespace).
add_dependencies(world_server_test deltamap-world)
# TeamWorld with the fork-lift body (no LCM).
deltamap_test(team_world_test
  SOURCES team_world_test.cpp
  DEPS deltamap_simulator_batch_runner deltamap_test_support yaml-cpp
  LABELS simulator)
