# Deterministic replay of the parser fuzz bodies of tests/fuzz/ (gcc, normal suite).
deltamap_test(fuzz_replay_test
  SOURCES fuzz_replay_test.cpp
  DEPS deltamap_hal_carmen deltamap_hal_files deltamap_hal_lcm deltamap_daemon_config
       deltamap_daemon_exchange deltamap_simulator_world deltamap_daemon_persistence
       deltamap_daemon_daemon_config ZLIB::ZLIB
  LABELS fuzz)
