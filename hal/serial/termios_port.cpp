#include "hal/serial/termios_port.h"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "hal/serial/termios2.h"

namespace deltamap::hal {
namespace {

// Maps a rate to its termios constant; B0 when there is none.
speed_t speedConstant(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 500000:
      return B500000;
    default:
      return B0;
  }
}

core::Status ioError(const std::string& what, const std::string& path) {
  return core::Status(core::StatusCode::kIoError, what + " " + path + ": " + std::strerror(errno));
}

int pollTimeoutMs(std::int64_t timeout_us) {
  if (timeout_us <= 0) return 0;
  const std::int64_t ms = (timeout_us + 999) / 1000;
  return ms > 1000000 ? 1000000 : static_cast<int>(ms);
}

}  // namespace

bool isSupportedBaud(int baud) { return speedConstant(baud) != B0; }

core::Result<std::unique_ptr<TermiosSerialPort>> TermiosSerialPort::open(const std::string& path,
                                                                         int baud) {
  if (!isSupportedBaud(baud)) {
    return core::invalidArgument("unsupported baud rate " + std::to_string(baud));
  }
  std::unique_ptr<TermiosSerialPort> port(new TermiosSerialPort(path, baud));
  core::Status status = port->openFd();
  if (!status.isOk()) return status;
  return port;
}

TermiosSerialPort::~TermiosSerialPort() { closeFd(); }

core::Status TermiosSerialPort::openFd() {
  closeFd();
  const int fd = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) {
      return core::Status(core::StatusCode::kNotFound, "no serial device " + path_);
    }
    return ioError("cannot open", path_);
  }
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    core::Status status = ioError("not a serial device:", path_);
    ::close(fd);
    return status;
  }
  cfmakeraw(&tio);
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | PARENB | CRTSCTS | CSIZE);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (tcsetattr(fd, TCSANOW, &tio) != 0) {
    core::Status status = ioError("cannot set raw mode on", path_);
    ::close(fd);
    return status;
  }
  fd_ = fd;
  core::Status status = setBaud(baud_);
  if (!status.isOk()) {
    closeFd();
    return status;
  }
  tcflush(fd_, TCIOFLUSH);
  return core::Status::ok();
}

void TermiosSerialPort::closeFd() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

core::Status TermiosSerialPort::setBaud(int baud) {
  const speed_t speed = speedConstant(baud);
  if (speed == B0) return core::invalidArgument("unsupported baud rate " + std::to_string(baud));
  if (fd_ < 0) return core::Status(core::StatusCode::kFailedPrecondition, "port closed");
  tcdrain(fd_);
  if (baud == 500000 && detail::setBaudTermios2(fd_, baud)) {
    baud_ = baud;
    return core::Status::ok();
  }
  termios tio{};
  if (tcgetattr(fd_, &tio) != 0) return ioError("tcgetattr failed on", path_);
  cfsetispeed(&tio, speed);
  cfsetospeed(&tio, speed);
  if (tcsetattr(fd_, TCSANOW, &tio) != 0) {
    return ioError("cannot set " + std::to_string(baud) + " baud on", path_);
  }
  baud_ = baud;
  return core::Status::ok();
}

int TermiosSerialPort::kernelBaud() const { return fd_ >= 0 ? detail::getBaudTermios2(fd_) : 0; }

core::Status TermiosSerialPort::write(const std::uint8_t* data, std::size_t size) {
  if (fd_ < 0) return core::Status(core::StatusCode::kUnavailable, "port closed: " + path_);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd_, data + done, size - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
      return core::Status(core::StatusCode::kUnavailable,
                          "write to " + path_ + " failed: " + std::strerror(errno));
    }
    pollfd pfd{fd_, POLLOUT, 0};
    const int r = ::poll(&pfd, 1, 1000);
    if (r == 0) return core::Status(core::StatusCode::kTimeout, "write to " + path_ + " timed out");
    if (r < 0 && errno != EINTR) return ioError("poll failed on", path_);
    if (r > 0 && (pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) {
      return core::Status(core::StatusCode::kUnavailable, "device gone: " + path_);
    }
  }
  return core::Status::ok();
}

long TermiosSerialPort::read(std::uint8_t* buffer, std::size_t capacity, std::int64_t timeout_us) {
  if (fd_ < 0) return -1;
  if (capacity == 0) return 0;
  pollfd pfd{fd_, POLLIN, 0};
  int r = 0;
  do {
    r = ::poll(&pfd, 1, pollTimeoutMs(timeout_us));
  } while (r < 0 && errno == EINTR);
  if (r < 0) return -1;
  if (r == 0) return 0;
  if ((pfd.revents & POLLIN) == 0 && (pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) {
    return -1;
  }
  const ssize_t n = ::read(fd_, buffer, capacity);
  if (n > 0) return static_cast<long>(n);
  if (n == 0) return -1;  // end of file: the other side closed
  if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return 0;
  return -1;  // EIO and friends: the device vanished
}

core::Status TermiosSerialPort::flush() {
  if (fd_ < 0) return core::Status(core::StatusCode::kUnavailable, "port closed: " + path_);
  if (tcflush(fd_, TCIOFLUSH) != 0) return ioError("tcflush failed on", path_);
  return core::Status::ok();
}

core::Status TermiosSerialPort::reopen() { return openFd(); }

}  // namespace deltamap::hal
