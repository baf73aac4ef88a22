# daemon/: deltamapd.
deltamap_add_parts(config exchange)
deltamap_umbrella(deltamap_daemon deltamap_daemon_)
