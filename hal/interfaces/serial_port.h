#pragma once

#include <cstddef>
#include <cstdint>

#include "core/types/status.h"

namespace deltamap::hal {

// Byte line under the serial drivers (STYLE.md habit 1): a real termios port, a pty to an
// emulator, or a fake in tests.
class SerialPort {
 public:
  virtual ~SerialPort() = default;
  // Changes the line rate (9600, 19200, 38400, 57600, 115200, 500000 ...).
  virtual core::Status setBaud(int baud) = 0;
  virtual int baud() const = 0;
  // Writes all bytes or fails.
  virtual core::Status write(const std::uint8_t* data, std::size_t size) = 0;
  // Reads up to capacity bytes, waiting at most timeout_us for the first; returns the count
  // (0 on timeout) or a negative value when the device vanished.
  virtual long read(std::uint8_t* buffer, std::size_t capacity, std::int64_t timeout_us) = 0;
  // Drops unread input and unsent output.
  virtual core::Status flush() = 0;
  // Closes and opens the device again (after it vanished).
  virtual core::Status reopen() = 0;
  virtual bool isOpen() const = 0;
};

}  // namespace deltamap::hal
