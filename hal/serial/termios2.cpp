#include "hal/serial/termios2.h"

#include <asm/termbits.h>
#include <sys/ioctl.h>

namespace deltamap::hal::detail {

bool setBaudTermios2(int fd, int baud) {
  struct termios2 tio {};
  if (ioctl(fd, TCGETS2, &tio) != 0) return false;
  tio.c_cflag &= ~static_cast<tcflag_t>(CBAUD | (CBAUD << IBSHIFT));
  tio.c_cflag |= BOTHER | (BOTHER << IBSHIFT);
  tio.c_ispeed = static_cast<speed_t>(baud);
  tio.c_ospeed = static_cast<speed_t>(baud);
  if (ioctl(fd, TCSETS2, &tio) != 0) return false;
  struct termios2 check {};
  if (ioctl(fd, TCGETS2, &check) != 0) return false;
  return static_cast<int>(check.c_ospeed) == baud;
}

int getBaudTermios2(int fd) {
  struct termios2 tio {};
  if (ioctl(fd, TCGETS2, &tio) != 0) return 0;
  return static_cast<int>(tio.c_ospeed);
}

}  // namespace deltamap::hal::detail
