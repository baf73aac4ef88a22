deltamap_test(serial_test
  SOURCES termios_port_test.cpp pty_test.cpp
  DEPS deltamap_hal_serial
  LABELS hal threads)
