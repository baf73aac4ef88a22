#include "hal/serial/termios_port.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <string>
#include <vector>

#include "hal/serial/pty.h"

namespace deltamap::hal {
namespace {

// Reads from the device until count bytes arrived or a read times out.
std::vector<std::uint8_t> readDevice(PtyDevice* device, std::size_t count) {
  std::vector<std::uint8_t> out;
  std::uint8_t buffer[256];
  while (out.size() < count) {
    const long n = device->read(buffer, sizeof(buffer), 1000000);
    if (n <= 0) break;
    out.insert(out.end(), buffer, buffer + n);
  }
  return out;
}

TEST(TermiosSerialPortTest, RejectsUnsupportedBaud) {
  auto port = TermiosSerialPort::open("/dev/null", 12345);
  ASSERT_FALSE(port.isOk());
  EXPECT_EQ(port.status().code(), core::StatusCode::kInvalidArgument);
}

TEST(TermiosSerialPortTest, MissingDeviceIsNotFound) {
  auto port = TermiosSerialPort::open("/nonexistent/ttyLMS", 9600);
  ASSERT_FALSE(port.isOk());
  EXPECT_EQ(port.status().code(), core::StatusCode::kNotFound);
}

TEST(TermiosSerialPortTest, NonTerminalIsAnError) {
  auto port = TermiosSerialPort::open("/dev/null", 9600);
  ASSERT_FALSE(port.isOk());
  EXPECT_EQ(port.status().code(), core::StatusCode::kIoError);
}

TEST(TermiosSerialPortTest, BytesTravelBothWays) {
  auto device = PtyDevice::create();
  ASSERT_TRUE(device.isOk()) << device.status().toString();
  auto port = TermiosSerialPort::open((*device)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk()) << port.status().toString();
  // All 256 byte values pass unchanged in raw mode (no CR/LF mapping, no XON/XOFF).
  std::vector<std::uint8_t> all(256);
  for (int i = 0; i < 256; ++i) all[i] = static_cast<std::uint8_t>(i);
  ASSERT_TRUE((*port)->write(all.data(), all.size()).isOk());
  EXPECT_EQ(readDevice(device->get(), all.size()), all);
  ASSERT_EQ((*device)->write(all.data(), all.size()), 256);
  std::vector<std::uint8_t> got;
  std::uint8_t buffer[512];
  while (got.size() < all.size()) {
    const long n = (*port)->read(buffer, sizeof(buffer), 1000000);
    ASSERT_GT(n, 0);
    got.insert(got.end(), buffer, buffer + n);
  }
  EXPECT_EQ(got, all);
}

TEST(TermiosSerialPortTest, ReadTimesOutWithZero) {
  auto device = PtyDevice::create();
  ASSERT_TRUE(device.isOk());
  auto port = TermiosSerialPort::open((*device)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  std::uint8_t buffer[16];
  EXPECT_EQ((*port)->read(buffer, sizeof(buffer), 2000), 0);
}

TEST(TermiosSerialPortTest, BaudChangesReachTheKernel) {
  auto device = PtyDevice::create();
  ASSERT_TRUE(device.isOk());
  auto port = TermiosSerialPort::open((*device)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  for (int baud : {9600, 19200, 38400, 57600, 115200, 230400, 500000, 38400, 9600}) {
    ASSERT_TRUE((*port)->setBaud(baud).isOk()) << baud;
    EXPECT_EQ((*port)->baud(), baud);
    EXPECT_EQ((*port)->kernelBaud(), baud);
    // Spec C9: the master side reports the speed the slave was set to.
    EXPECT_EQ((*device)->slaveBaud(), baud);
  }
  EXPECT_FALSE((*port)->setBaud(1234).isOk());
  EXPECT_EQ((*port)->baud(), 9600);
}

TEST(TermiosSerialPortTest, FlushDropsUnreadInput) {
  auto device = PtyDevice::create();
  ASSERT_TRUE(device.isOk());
  auto port = TermiosSerialPort::open((*device)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  const std::uint8_t stale[4] = {1, 2, 3, 4};
  ASSERT_EQ((*device)->write(stale, 4), 4);
  usleep(20000);
  ASSERT_TRUE((*port)->flush().isOk());
  const std::uint8_t fresh[1] = {9};
  ASSERT_EQ((*device)->write(fresh, 1), 1);
  std::uint8_t buffer[16];
  ASSERT_EQ((*port)->read(buffer, sizeof(buffer), 1000000), 1);
  EXPECT_EQ(buffer[0], 9);
}

TEST(TermiosSerialPortTest, VanishedDeviceReadsNegativeAndReopenFindsTheNewOne) {
  const std::string link =
      std::string(DELTAMAP_BINARY_DIR) + "/serial_test_link_" + std::to_string(getpid());
  auto device = PtyDevice::create();
  ASSERT_TRUE(device.isOk());
  ASSERT_TRUE((*device)->linkSlave(link).isOk());
  auto port = TermiosSerialPort::open(link, 38400);
  ASSERT_TRUE(port.isOk()) << port.status().toString();
  device = core::Status(core::StatusCode::kUnavailable, "gone");  // destroys the old device
  std::uint8_t buffer[16];
  EXPECT_LT((*port)->read(buffer, sizeof(buffer), 100000), 0);
  EXPECT_FALSE((*port)->reopen().isOk());  // the link was removed with the device

  auto replacement = PtyDevice::create();
  ASSERT_TRUE(replacement.isOk());
  ASSERT_TRUE((*replacement)->linkSlave(link).isOk());
  ASSERT_TRUE((*port)->reopen().isOk());
  EXPECT_TRUE((*port)->isOpen());
  EXPECT_EQ((*replacement)->slaveBaud(), 38400);
  const std::uint8_t hello[2] = {0x02, 0x80};
  ASSERT_TRUE((*port)->write(hello, 2).isOk());
  EXPECT_EQ(readDevice(replacement->get(), 2), std::vector<std::uint8_t>({0x02, 0x80}));
}

}  // namespace
}  // namespace deltamap::hal
