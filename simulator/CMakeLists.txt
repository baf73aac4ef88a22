# simulator/: warehouse world, dynamics, sensors, device emulators, world server, batch runner.
deltamap_add_parts(world dynamics sensors devices sim_hal batch_runner world_server metrics)
deltamap_umbrella(deltamap_simulator deltamap_simulator_)
