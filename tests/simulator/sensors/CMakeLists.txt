deltamap_test(sensors_test SOURCES sensors_test.cpp
  DEPS deltamap_simulator_sensors deltamap_simulator_dynamics deltamap_simulator_world)
if(TARGET deltamap_core_grid)
  target_compile_definitions(sensors_test PRIVATE DELTAMAP_SIM_HAVE_LASER=1)
endif()
