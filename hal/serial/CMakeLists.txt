deltamap_library(deltamap_hal_serial SOURCES termios_port.cpp termios2.cpp pty.cpp PUBLIC_DEPS
                     deltamap_hal_interfaces deltamap_core_types)
