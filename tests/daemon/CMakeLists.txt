deltamap_add_parts(config transport persistence rt_loop app)
