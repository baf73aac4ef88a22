deltamap_test(daemon_app_test SOURCES daemon_app_test.cpp
  DEPS deltamap_daemon_app deltamap_simulator_devices deltamap_test_daemon_support
  LABELS daemon threads hil TIMEOUT 600)
