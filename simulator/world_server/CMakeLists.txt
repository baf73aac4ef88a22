# simulator/world_server: the team's world stepped in lockstep (TeamWorld, usable by any runner:
# it needs only scenario.h's types), and the world server process deltamap-world serving each
# robot's HAL over LCM or through the device emulators.
deltamap_library(deltamap_simulator_team_world
  SOURCES team_world.cpp
  PUBLIC_DEPS deltamap_simulator_world deltamap_simulator_dynamics deltamap_simulator_sensors
              deltamap_simulator_sim_hal deltamap_hal_files deltamap_core_grid yaml-cpp)
deltamap_library(deltamap_simulator_world_server
  SOURCES world_server.cpp truth_tiles.cpp
  PUBLIC_DEPS deltamap_simulator_team_world deltamap_simulator_batch_runner
              deltamap_simulator_devices deltamap_hal_lcm deltamap_hal_serial Threads::Threads)
deltamap_executable(deltamap-world
  SOURCES main.cpp
  DEPS deltamap_simulator_world_server deltamap_hal_lcm CLI11::CLI11 Threads::Threads)
