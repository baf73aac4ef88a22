deltamap_test(hal_backends_test SOURCES backends_test.cpp
  DEPS deltamap_hal_backends deltamap_simulator_devices
  LABELS hal hil threads TIMEOUT 120)
