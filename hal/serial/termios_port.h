#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "core/types/status.h"
#include "hal/interfaces/serial_port.h"

namespace deltamap::hal {

// Baud rates TermiosSerialPort accepts (9600 ... 500000; 500000 goes through termios2).
bool isSupportedBaud(int baud);

// A serial device (real UART, USB adapter or pty slave) in raw 8N1 mode without flow control.
class TermiosSerialPort final : public SerialPort {
 public:
  // Opens path at baud (9600, 19200, 38400, 57600, 115200, 230400 or 500000) in raw mode.
  static core::Result<std::unique_ptr<TermiosSerialPort>> open(const std::string& path, int baud);

  ~TermiosSerialPort() override;
  TermiosSerialPort(const TermiosSerialPort&) = delete;
  TermiosSerialPort& operator=(const TermiosSerialPort&) = delete;

  // Changes the line rate after the output queue drained; 500000 uses termios2 BOTHER
  // (TCSETS2) and falls back to the standard B500000 constant.
  core::Status setBaud(int baud) override;
  int baud() const override { return baud_; }
  // Writes all bytes (waits for room up to 1 s) or fails.
  core::Status write(const std::uint8_t* data, std::size_t size) override;
  // Waits up to timeout_us for input via poll(); returns bytes read, 0 on timeout, -1 when the
  // device is gone (EOF, EIO, hang-up) or the port is closed.
  long read(std::uint8_t* buffer, std::size_t capacity, std::int64_t timeout_us) override;
  // Discards unread input and unsent output (tcflush TCIOFLUSH).
  core::Status flush() override;
  // Closes and opens the same path again at the current baud (after the device vanished).
  core::Status reopen() override;
  bool isOpen() const override { return fd_ >= 0; }

  // The device path this port was opened with.
  const std::string& path() const { return path_; }
  // The line rate the kernel reports for the open descriptor (0 if unknown).
  int kernelBaud() const;

 private:
  TermiosSerialPort(std::string path, int baud) : path_(std::move(path)), baud_(baud) {}
  core::Status openFd();
  void closeFd();

  std::string path_;
  int baud_;
  int fd_ = -1;
};

}  // namespace deltamap::hal
