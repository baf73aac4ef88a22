# daemon/: deltamapd.
deltamap_add_parts(config persistence)
deltamap_umbrella(deltamap_daemon deltamap_daemon_)
