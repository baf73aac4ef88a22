#include "hal/serial/pty.h"

#include <gtest/gtest.h>
#include <termios.h>
#include <unistd.h>

#include "hal/serial/termios2.h"

namespace deltamap::hal {
namespace {

TEST(PtyTest, OpensRawPairAtNineSixHundred) {
  auto pair = openPty();
  ASSERT_TRUE(pair.isOk()) << pair.status().toString();
  EXPECT_GE(pair->master_fd, 0);
  EXPECT_GE(pair->slave_fd, 0);
  EXPECT_EQ(pair->slave_path.rfind("/dev/pts/", 0), 0u) << pair->slave_path;
  termios tio{};
  ASSERT_EQ(tcgetattr(pair->slave_fd, &tio), 0);
  EXPECT_EQ(tio.c_lflag & (ICANON | ECHO), 0u);
  EXPECT_EQ(tio.c_oflag & OPOST, 0u);
  EXPECT_EQ(tio.c_cflag & CSIZE, static_cast<tcflag_t>(CS8));
  EXPECT_EQ(cfgetospeed(&tio), static_cast<speed_t>(B9600));
  closePty(&*pair);
  EXPECT_EQ(pair->master_fd, -1);
  EXPECT_EQ(pair->slave_fd, -1);
}

TEST(PtyTest, Termios2CustomSpeedWorksOnPtyAndShowsOnMaster) {
  auto pair = openPty();
  ASSERT_TRUE(pair.isOk());
  // BOTHER/TCSETS2 is the custom-baud path; a pty accepts it (unlike ASYNC_SPD_CUST).
  EXPECT_TRUE(detail::setBaudTermios2(pair->slave_fd, 500000));
  EXPECT_EQ(detail::getBaudTermios2(pair->slave_fd), 500000);
  EXPECT_EQ(detail::getBaudTermios2(pair->master_fd), 500000);
  EXPECT_TRUE(detail::setBaudTermios2(pair->slave_fd, 250000));
  EXPECT_EQ(detail::getBaudTermios2(pair->master_fd), 250000);
  closePty(&*pair);
}

TEST(PtyTest, DeviceWriteWithoutReaderLosesNothingUntilTheQueueIsFull) {
  auto device = PtyDevice::create();
  ASSERT_TRUE(device.isOk());
  std::uint8_t block[1024] = {};
  long total = 0;
  for (int i = 0; i < 1000; ++i) {
    const long n = (*device)->write(block, sizeof(block));
    ASSERT_GE(n, 0);
    if (n == 0) break;
    total += n;
  }
  // The slave's input queue is bounded: the device sees a full line, never blocks.
  EXPECT_GT(total, 0);
  EXPECT_LT(total, 1000L * 1024);
}

TEST(PtyTest, LinkSlaveCreatesAndRemovesSymlink) {
  const std::string link =
      std::string(DELTAMAP_BINARY_DIR) + "/pty_test_link_" + std::to_string(getpid());
  {
    auto device = PtyDevice::create();
    ASSERT_TRUE(device.isOk());
    ASSERT_TRUE((*device)->linkSlave(link).isOk());
    char target[256] = {};
    const ssize_t n = readlink(link.c_str(), target, sizeof(target) - 1);
    ASSERT_GT(n, 0);
    EXPECT_EQ(std::string(target), (*device)->slavePath());
  }
  EXPECT_NE(access(link.c_str(), F_OK), 0);
}

}  // namespace
}  // namespace deltamap::hal
