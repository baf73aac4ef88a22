#pragma once

#include <memory>
#include <string>

#include "core/types/status.h"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/laser_scanner.h"
#include "hal/interfaces/mobile_base.h"
#include "hal/interfaces/serial_port.h"
#include "hal/lcm/lcm_link.h"
#include "hal/lms200/lms200_driver.h"
#include "hal/p2os/p2os_driver.h"

namespace lcm {
class LCM;
}

namespace deltamap::hal {

// Where a device comes from: a serial line (real hardware, or the simulator's byte-exact
// emulators on ptys: hardware-in-the-loop) or the simulator's world server over LCM.
enum class BackendKind { kSerial, kLcm };
const char* backendKindName(BackendKind kind);
core::Result<BackendKind> parseBackendKind(const std::string& name);

// Which backends a robot's daemon uses; the daemon binary is the same for all of them.
struct HalConfig {
  BackendKind laser = BackendKind::kSerial;
  BackendKind base = BackendKind::kSerial;
  std::string laser_port = "/dev/ttyUSB0";
  std::string base_port = "/dev/ttyUSB1";
  int base_baud = 9600;  // P2OS host port rate at connection
  Lms200Options lms200;
  P2osDriverOptions p2os;
  LcmHalOptions lcm;  // robot id and channel prefix of the world server
  core::Status validate() const;
};

// The opened devices. Destruction order stops the drivers before their ports close.
struct HalBackends {
  std::unique_ptr<Clock> clock;  // simulated time when any device is LCM-served, else steady
  std::unique_ptr<SerialPort> laser_port;
  std::unique_ptr<SerialPort> base_port;
  std::unique_ptr<LaserScanner> laser;
  std::unique_ptr<MobileBase> base;
  ~HalBackends();
};

// Opens and starts the configured devices (serial drivers run their start-up: LMS200 baud
// probing and configuration, P2OS handshake). lcm is needed only for kLcm backends (its handle
// loop is the caller's). Errors name the device and the port.
core::Result<std::unique_ptr<HalBackends>> openBackends(const HalConfig& config, ::lcm::LCM* lcm);

}  // namespace deltamap::hal
