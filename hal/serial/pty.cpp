#include "hal/serial/pty.h"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "hal/serial/termios2.h"

namespace deltamap::hal {
namespace {

bool makeRaw(int fd) {
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) return false;
  cfmakeraw(&tio);
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | PARENB | CRTSCTS | CSIZE);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  cfsetispeed(&tio, B9600);
  cfsetospeed(&tio, B9600);
  return tcsetattr(fd, TCSANOW, &tio) == 0;
}

}  // namespace

core::Result<PtyPair> openPty() {
  PtyPair pair;
  if (openpty(&pair.master_fd, &pair.slave_fd, nullptr, nullptr, nullptr) != 0) {
    return core::Status(core::StatusCode::kIoError,
                        std::string("openpty failed: ") + std::strerror(errno));
  }
  char name[128] = {};
  if (ptsname_r(pair.master_fd, name, sizeof(name)) != 0 || !makeRaw(pair.slave_fd) ||
      !makeRaw(pair.master_fd)) {
    const std::string reason = std::strerror(errno);
    closePty(&pair);
    return core::Status(core::StatusCode::kIoError, "cannot configure pty: " + reason);
  }
  pair.slave_path = name;
  const int flags = fcntl(pair.master_fd, F_GETFL);
  fcntl(pair.master_fd, F_SETFL, flags | O_NONBLOCK);
  fcntl(pair.master_fd, F_SETFD, FD_CLOEXEC);
  fcntl(pair.slave_fd, F_SETFD, FD_CLOEXEC);
  return pair;
}

void closePty(PtyPair* pair) {
  if (pair->master_fd >= 0) ::close(pair->master_fd);
  if (pair->slave_fd >= 0) ::close(pair->slave_fd);
  pair->master_fd = -1;
  pair->slave_fd = -1;
}

core::Result<std::unique_ptr<PtyDevice>> PtyDevice::create() {
  core::Result<PtyPair> pair = openPty();
  if (!pair.isOk()) return pair.status();
  return std::unique_ptr<PtyDevice>(new PtyDevice(std::move(pair).value()));
}

PtyDevice::~PtyDevice() {
  if (!link_path_.empty()) ::unlink(link_path_.c_str());
  closePty(&pair_);
}

long PtyDevice::read(std::uint8_t* buffer, std::size_t capacity, std::int64_t timeout_us) {
  if (pair_.master_fd < 0) return -1;
  pollfd pfd{pair_.master_fd, POLLIN, 0};
  const int timeout_ms = timeout_us <= 0 ? 0 : static_cast<int>((timeout_us + 999) / 1000);
  int r = 0;
  do {
    r = ::poll(&pfd, 1, timeout_ms);
  } while (r < 0 && errno == EINTR);
  if (r <= 0) return r < 0 ? -1 : 0;
  if ((pfd.revents & POLLIN) == 0) return 0;
  const ssize_t n = ::read(pair_.master_fd, buffer, capacity);
  if (n >= 0) return static_cast<long>(n);
  if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR || errno == EIO) return 0;
  return -1;
}

long PtyDevice::write(const std::uint8_t* data, std::size_t size) {
  if (pair_.master_fd < 0) return -1;
  const ssize_t n = ::write(pair_.master_fd, data, size);
  if (n >= 0) return static_cast<long>(n);
  if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return 0;
  return -1;
}

int PtyDevice::slaveBaud() const {
  return pair_.master_fd >= 0 ? detail::getBaudTermios2(pair_.master_fd) : 0;
}

core::Status PtyDevice::linkSlave(const std::string& link_path) {
  ::unlink(link_path.c_str());
  if (::symlink(pair_.slave_path.c_str(), link_path.c_str()) != 0) {
    return core::Status(core::StatusCode::kIoError,
                        "cannot link " + link_path + ": " + std::strerror(errno));
  }
  link_path_ = link_path;
  return core::Status::ok();
}

}  // namespace deltamap::hal
