deltamap_add_parts(world dynamics sensors devices sim_hal batch_runner world_server metrics)
