#pragma once

#include "core/types/scan.h"
#include "deltamap/laser_scan_t.hpp"
#include "deltamap/odometry_t.hpp"
#include "hal/interfaces/mobile_base.h"

// Conversions between core types and deltamap LCM messages (header fields are the caller's,
// except stamp_us, which carries the sample time). None allocates once the message's vectors
// hold MAX_BEAMS capacity (reserveMessage).
namespace deltamap::hal {

// Fills msg's beam geometry, ranges, flags and header.stamp_us from scan.
void scanToMessage(const core::Scan& scan, deltamap::laser_scan_t* msg);
// Fills scan from a validated message (validateMessage / checkedDecode succeeded).
void messageToScan(const deltamap::laser_scan_t& msg, core::Scan* scan);
// Fills msg's odometry, base state and header.stamp_us.
void odometryToMessage(const core::Odometry& odometry, const BaseStatus& status,
                       deltamap::odometry_t* msg);
// Fills odometry and status (connected = true) from a validated message.
void messageToOdometry(const deltamap::odometry_t& msg, core::Odometry* odometry,
                       BaseStatus* status);

}  // namespace deltamap::hal
