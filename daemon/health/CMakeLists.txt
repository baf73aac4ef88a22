# daemon/health: the supervisor thread (loop deadline watchdog, systemd notify, CPU / RSS) and
# the loop's allocation-free log ring.
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
deltamap_library(deltamap_daemon_health
  SOURCES process_usage.cpp supervisor.cpp
  PUBLIC_DEPS deltamap_core_common deltamap_hal_interfaces Threads::Threads
  DEPS PkgConfig::SYSTEMD)
