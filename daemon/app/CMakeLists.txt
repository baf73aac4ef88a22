# daemon/app: deltamapd itself (start-up, resume, shutdown) and its command line.
deltamap_library(deltamap_daemon_app
  SOURCES daemon_app.cpp
  PUBLIC_DEPS deltamap_daemon_rt_loop deltamap_daemon_daemon_config deltamap_hal_backends
              deltamap_hal_files)
deltamap_executable(deltamapd
  SOURCES main.cpp
  DEPS deltamap_daemon_app CLI11::CLI11)
