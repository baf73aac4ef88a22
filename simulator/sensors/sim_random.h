#pragma once

#include <cmath>
#include <cstdint>

#include "core/motion/seeded_random.h"

namespace deltamap::sim {

// Seeded pseudo-random source for the simulator: core's SeededRandom (splitmix64-seeded
// xoshiro256**, the same numbers with every standard library), plus normal variates.
class SimRandom : public core::SeededRandom {
 public:
  using core::SeededRandom::SeededRandom;
  // Standard normal (Box-Muller, one value per call).
  double normal() {
    double u1 = uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
};

}  // namespace deltamap::sim
