# daemon/: deltamapd.
deltamap_add_parts(config transport persistence rt_loop app)
deltamap_umbrella(deltamap_daemon deltamap_daemon_)
