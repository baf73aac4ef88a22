deltamap_add_parts(support config exchange persistence transport rt_loop app)
