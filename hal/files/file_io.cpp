#include "hal/files/file_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace deltamap::hal {
namespace {

core::Status openError(const std::string& path, int error) {
  const core::StatusCode code = (error == ENOENT || error == ENOTDIR) ? core::StatusCode::kNotFound
                                                                      : core::StatusCode::kIoError;
  return core::Status(code, path + ": cannot open: " + std::strerror(error));
}

// Closes a file descriptor when it goes out of scope.
class FdCloser {
 public:
  explicit FdCloser(int fd) : fd_(fd) {}
  ~FdCloser() {
    if (fd_ >= 0) ::close(fd_);
  }
  FdCloser(const FdCloser&) = delete;
  FdCloser& operator=(const FdCloser&) = delete;

 private:
  int fd_;
};

// Opens a regular file for reading and returns its descriptor and size.
core::Status openRegular(const std::string& path, int* fd_out, std::int64_t* size_out) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return openError(path, errno);
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    const int error = errno;
    ::close(fd);
    return core::Status(core::StatusCode::kIoError,
                        path + ": cannot stat: " + std::strerror(error));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return core::Status(core::StatusCode::kIoError, path + ": not a regular file");
  }
  *fd_out = fd;
  *size_out = static_cast<std::int64_t>(st.st_size);
  return core::Status::ok();
}

// Reads up to n bytes from fd into out (resized to what was read).
core::Status readUpTo(const std::string& path, int fd, std::int64_t n, std::string* out) {
  out->resize(static_cast<std::size_t>(n));
  std::int64_t got = 0;
  while (got < n) {
    const ssize_t r = ::read(fd, out->data() + got, static_cast<std::size_t>(n - got));
    if (r < 0) {
      if (errno == EINTR) continue;
      return core::Status(core::StatusCode::kIoError,
                          path + ": read error: " + std::strerror(errno));
    }
    if (r == 0) break;
    got += r;
  }
  out->resize(static_cast<std::size_t>(got));
  return core::Status::ok();
}

}  // namespace

core::Result<std::int64_t> fileSize(const std::string& path) {
  int fd = -1;
  std::int64_t size = 0;
  core::Status s = openRegular(path, &fd, &size);
  if (!s) return s;
  ::close(fd);
  return size;
}

core::Result<std::string> readFilePrefix(const std::string& path, std::int64_t max_bytes) {
  int fd = -1;
  std::int64_t size = 0;
  core::Status s = openRegular(path, &fd, &size);
  if (!s) return s;
  FdCloser closer(fd);
  std::string out;
  s = readUpTo(path, fd, size < max_bytes ? size : max_bytes, &out);
  if (!s) return s;
  return out;
}

core::Result<std::string> readFile(const std::string& path, std::int64_t max_bytes) {
  int fd = -1;
  std::int64_t size = 0;
  core::Status s = openRegular(path, &fd, &size);
  if (!s) return s;
  FdCloser closer(fd);
  if (size > max_bytes) {
    return core::outOfRange(path + ": file of " + std::to_string(size) +
                            " bytes exceeds the limit of " + std::to_string(max_bytes) + " bytes");
  }
  std::string out;
  s = readUpTo(path, fd, size, &out);
  if (!s) return s;
  if (static_cast<std::int64_t>(out.size()) != size) {
    return core::dataLoss(path + ": file shrank while being read");
  }
  return out;
}

core::Status writeFileAtomic(const std::string& path, std::string_view bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int error = errno;
    return core::Status(error == ENOENT ? core::StatusCode::kNotFound : core::StatusCode::kIoError,
                        path + ": cannot create: " + std::strerror(error));
  }
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      const int error = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      return core::Status(core::StatusCode::kIoError,
                          path + ": write error: " + std::strerror(error));
    }
    done += static_cast<std::size_t>(w);
  }
  const bool synced = ::fsync(fd) == 0;
  const int sync_error = errno;
  const bool closed = ::close(fd) == 0;
  if (!synced || !closed) {
    const int error = synced ? errno : sync_error;
    ::unlink(tmp.c_str());
    return core::Status(core::StatusCode::kIoError,
                        path + ": write error: " + std::strerror(error));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int error = errno;
    ::unlink(tmp.c_str());
    return core::Status(core::StatusCode::kIoError,
                        path + ": cannot rename into place: " + std::strerror(error));
  }
  return core::Status::ok();
}

std::string parentFolder(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const std::size_t slash = p.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return p.substr(0, slash);
}

std::string baseName(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const std::size_t slash = p.find_last_of('/');
  return slash == std::string::npos ? p : p.substr(slash + 1);
}

}  // namespace deltamap::hal
