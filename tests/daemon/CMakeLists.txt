deltamap_add_parts(config exchange)
