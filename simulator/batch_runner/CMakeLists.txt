deltamap_library(deltamap_simulator_batch_runner
  SOURCES scenario.cpp robot_brain.cpp wander_brain.cpp delta_mapper_brain.cpp batch_runner.cpp
          coverage_link.cpp coverage_record.cpp
  PUBLIC_DEPS deltamap_simulator_world deltamap_simulator_dynamics deltamap_simulator_sensors
              deltamap_simulator_sim_hal deltamap_simulator_metrics deltamap_core_grid
              deltamap_core_delta_mapper deltamap_simulator_team_world
              deltamap_hal_files deltamap_hal_interfaces deltamap_hal_lcm deltamap_core_motion
              deltamap_core_coverage deltamap_daemon_exchange yaml-cpp
  DEPS ${OpenCV_LIBS})
deltamap_executable(deltamap_sim
  SOURCES main.cpp
  DEPS deltamap_simulator_batch_runner CLI11::CLI11)
set_target_properties(deltamap_sim PROPERTIES OUTPUT_NAME deltamap-sim)
