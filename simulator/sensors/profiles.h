#pragma once

#include <string>
#include <vector>

#include "core/types/status.h"
#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/laser_model.h"

namespace deltamap::sim {

// Named sensor noise profiles, chosen in a scenario by `encoders: {profile: NAME}` and
// `laser: {profile: NAME}`; the section's other keys then override single fields. Where every
// number comes from is in profiles.cpp and docs/simulator.md.
//
// Odometry: "paper" — the noise of the paper's scenario files (config/single-robot.yaml and
// test1-3: wheel radii ±0.1 %, 0.5 mm/√m, one-step slips); "p3dx" — a Pioneer 3-DX on a
// warehouse floor (radii off 0.3-0.4 %, wheel base 1 %, 5 mm/√m, slips of lost traction lasting
// 0.2-1 s); "harsh" — twice p3dx, slips twice as frequent lasting 0.5-2 s.
core::Result<EncoderOptions> odometryProfile(const std::string& name);
// Laser (only noise fields; beam count, range and mount keep LaserOptions' defaults): "paper" —
// LaserOptions' defaults (1 cm Gaussian noise, 0.1 % invalid beams), what every shipped
// scenario uses; "lms200" — the LMS200 datasheet's mm-mode errors with dropouts, mixed pixels
// and spurious short returns; "harsh" — σ 15 mm and 0.5 % dropouts (issue #11's figures) with
// more mixed pixels and short returns.
core::Result<LaserOptions> laserProfile(const std::string& name);
std::vector<std::string> odometryProfileNames();
std::vector<std::string> laserProfileNames();

}  // namespace deltamap::sim
