# daemon/persistence: checksummed snapshots of map + time-map + pose (codec over bytes, a
# folder store with atomic durable writes, a writer thread off the real-time loop) and the
# ROS map / PNG exports written on shutdown.
deltamap_library(deltamap_daemon_persistence
  SOURCES snapshot_codec.cpp snapshot_store.cpp snapshot_writer.cpp
  PUBLIC_DEPS deltamap_core_delta_mapper deltamap_hal_files Threads::Threads
  DEPS ZLIB::ZLIB)
