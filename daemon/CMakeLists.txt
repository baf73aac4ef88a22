# daemon/: deltamapd.
deltamap_add_parts(config persistence transport)
deltamap_umbrella(deltamap_daemon deltamap_daemon_)
