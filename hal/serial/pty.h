#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "core/types/status.h"

namespace deltamap::hal {

// Both ends of a pseudo-terminal in raw mode: emulators own the master, drivers open slave_path.
// slave_fd is kept open by the creator so the slave keeps its settings and the master does not
// see EIO before a driver opens it; close both with closePty().
struct PtyPair {
  int master_fd = -1;
  std::string slave_path;
  int slave_fd = -1;
};

// Opens a new pty (openpty), sets raw 8N1 mode on both sides, makes the master non-blocking.
core::Result<PtyPair> openPty();

// Closes whichever descriptors of pair are open and marks them closed.
void closePty(PtyPair* pair);

// The device side of a pty for byte-for-byte emulators: owns a PtyPair, reads and writes the
// master, reports the line rate the driver set on the slave, and can publish the slave under
// a stable path (symlink) for tools.
class PtyDevice {
 public:
  // Opens a fresh pty.
  static core::Result<std::unique_ptr<PtyDevice>> create();
  ~PtyDevice();
  PtyDevice(const PtyDevice&) = delete;
  PtyDevice& operator=(const PtyDevice&) = delete;

  const std::string& slavePath() const { return pair_.slave_path; }
  int masterFd() const { return pair_.master_fd; }
  // Reads up to capacity bytes the driver wrote, waiting at most timeout_us; 0 on timeout,
  // negative on error.
  long read(std::uint8_t* buffer, std::size_t capacity, std::int64_t timeout_us);
  // Writes what the slave's input queue accepts now and returns that count (a line with no
  // listener loses bytes), or a negative value on error.
  long write(const std::uint8_t* data, std::size_t size);
  // The output speed the driver set on the slave, in bits per second, read from the master
  // (Linux forwards termios ioctls on a pty master to the slave; 0 when unavailable).
  int slaveBaud() const;
  // Creates (or replaces) a symlink at link_path pointing at the slave; removed on destruction.
  core::Status linkSlave(const std::string& link_path);

 private:
  explicit PtyDevice(PtyPair pair) : pair_(std::move(pair)) {}

  PtyPair pair_;
  std::string link_path_;
};

}  // namespace deltamap::hal
