#pragma once

namespace deltamap::hal::detail {

// Sets both line speeds of fd to baud with termios2 BOTHER (Linux TCSETS2); false if the
// kernel or driver refuses. Lives in its own file because <asm/termbits.h> clashes with
// <termios.h>.
bool setBaudTermios2(int fd, int baud);

// Reads the output line speed of fd with TCGETS2 (bits per second), or 0 when unavailable.
// On a pty master this reports the slave's setting (the kernel forwards mode ioctls).
int getBaudTermios2(int fd);

}  // namespace deltamap::hal::detail
