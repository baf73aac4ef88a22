deltamap_test(daemon_rt_loop_test SOURCES rt_loop_test.cpp
  DEPS deltamap_daemon_rt_loop deltamap_test_daemon_support LABELS daemon threads TIMEOUT 600)
