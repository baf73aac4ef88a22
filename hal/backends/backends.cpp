#include "hal/backends/backends.h"

#include "hal/lcm/lcm_clock.h"
#include "hal/lcm/lcm_laser_scanner.h"
#include "hal/lcm/lcm_mobile_base.h"
#include "hal/serial/termios_port.h"

namespace deltamap::hal {

const char* backendKindName(BackendKind kind) {
  return kind == BackendKind::kSerial ? "serial" : "lcm";
}

core::Result<BackendKind> parseBackendKind(const std::string& name) {
  if (name == "serial") return BackendKind::kSerial;
  if (name == "lcm") return BackendKind::kLcm;
  return core::invalidArgument("unknown backend '" + name + "' (expected serial or lcm)");
}

core::Status HalConfig::validate() const {
  if (laser == BackendKind::kSerial) {
    if (laser_port.empty()) return core::invalidArgument("hal.laser_port is empty");
    if (auto s = lms200.validate(); !s.isOk()) return s;
  }
  if (base == BackendKind::kSerial) {
    if (base_port.empty()) return core::invalidArgument("hal.base_port is empty");
    if (auto s = p2os.validate(); !s.isOk()) return s;
  }
  return core::Status::ok();
}

HalBackends::~HalBackends() {
  base.reset();
  laser.reset();
  base_port.reset();
  laser_port.reset();
  clock.reset();
}

core::Result<std::unique_ptr<HalBackends>> openBackends(const HalConfig& config, ::lcm::LCM* lcm) {
  if (auto s = config.validate(); !s.isOk()) return s;
  const bool any_lcm = config.laser == BackendKind::kLcm || config.base == BackendKind::kLcm;
  if (any_lcm && lcm == nullptr) {
    return core::invalidArgument("an LCM backend is configured but no LCM instance was given");
  }
  auto b = std::make_unique<HalBackends>();
  if (any_lcm) {
    auto clock = LcmClock::create(lcm, config.lcm);
    if (!clock.isOk()) return clock.status();
    b->clock = std::move(clock).value();
  } else {
    b->clock = std::make_unique<SteadyClock>();
  }

  if (config.laser == BackendKind::kSerial) {
    auto port = TermiosSerialPort::open(config.laser_port, 9600);  // LMS200 power-on rate
    if (!port.isOk())
      return core::Status(port.status().code(), "laser: " + port.status().message());
    b->laser_port = std::move(port).value();
    auto driver = Lms200Driver::create(b->laser_port.get(), b->clock.get(), config.lms200);
    if (!driver.isOk()) return driver.status();
    if (auto s = (*driver)->start(); !s.isOk()) {
      return core::Status(s.code(), "laser on " + config.laser_port + ": " + s.message());
    }
    b->laser = std::move(driver).value();
  } else {
    auto laser = LcmLaserScanner::create(lcm, config.lcm);
    if (!laser.isOk()) return laser.status();
    b->laser = std::move(laser).value();
  }

  if (config.base == BackendKind::kSerial) {
    auto port = TermiosSerialPort::open(config.base_port, config.base_baud);
    if (!port.isOk()) return core::Status(port.status().code(), "base: " + port.status().message());
    b->base_port = std::move(port).value();
    auto driver = std::make_unique<P2osDriver>(b->base_port.get(), b->clock.get(), config.p2os);
    if (auto s = driver->start(); !s.isOk()) {
      return core::Status(s.code(), "base on " + config.base_port + ": " + s.message());
    }
    b->base = std::move(driver);
  } else {
    auto base = LcmMobileBase::create(lcm, config.lcm, b->clock.get());
    if (!base.isOk()) return base.status();
    b->base = std::move(base).value();
  }
  return b;
}

}  // namespace deltamap::hal
