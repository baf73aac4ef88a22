deltamap_add_parts(support config persistence transport rt_loop app)
