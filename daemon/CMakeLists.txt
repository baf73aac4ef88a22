# daemon/: deltamapd.
deltamap_add_parts(config exchange persistence transport health rt_loop app)
deltamap_umbrella(deltamap_daemon deltamap_daemon_)
