deltamap_test(lms200_hil_test
  SOURCES lms200_hil_test.cpp lms200_allocation_test.cpp
  DEPS deltamap_hal_lms200 deltamap_simulator_devices
  LABELS hil threads
  TIMEOUT 120)
