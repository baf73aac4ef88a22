deltamap_test(daemon_app_test SOURCES daemon_app_test.cpp
  DEPS deltamap_daemon_app deltamap_simulator_devices deltamap_test_daemon_support
  LABELS daemon threads hil TIMEOUT 600)
# Runs the built deltamapd (and the emulator programs for the kill -9 test).
deltamap_test(deltamapd_binary_test SOURCES deltamapd_binary_test.cpp
  DEPS deltamap_daemon_persistence deltamap_hal_files LABELS daemon integration slow TIMEOUT 600)
add_dependencies(deltamapd_binary_test deltamapd deltamap-lms200-emulator deltamap-p2os-emulator)
