# tests/daemon/exchange: the map exchange engine and mirror over a fake lossy multicast network.
deltamap_test(exchange_test
  SOURCES exchange_test.cpp
  DEPS deltamap_daemon_exchange deltamap_hal_lcm deltamap_simulator_sim_hal deltamap_test_support
  LABELS daemon exchange
  TIMEOUT 600)
