# daemon/rt_loop: the real-time loop (HAL → DeltaMapper → velocity commands, team messages,
# pose / status, snapshots), the Δ-mapping worker thread and the status message builder.
deltamap_library(deltamap_daemon_rt_loop
  SOURCES rt_loop.cpp delta_mapping_worker.cpp status_reporter.cpp map_exchange_endpoint.cpp
  PUBLIC_DEPS deltamap_core_delta_mapper deltamap_core_motion deltamap_daemon_daemon_config
              deltamap_daemon_health deltamap_daemon_persistence deltamap_daemon_transport
              deltamap_daemon_exchange
              deltamap_core_coverage deltamap_hal_lcm deltamap_hal_interfaces)
