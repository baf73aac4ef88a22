#include "simulator/sensors/wheel_slip.h"

#include <cmath>

namespace deltamap::sim {

WheelSlip::WheelSlip(const EncoderOptions& options, std::uint64_t seed)
    : options_(options), random_(seed ^ 0x51195117ULL) {}

void WheelSlip::step(double dt_s, double ground_left_m, double ground_right_m) {
  if (remaining_s_ > 0.0) {
    slipping_s_ += dt_s;
    remaining_s_ -= dt_s;
    if (remaining_s_ > 1e-9) return;
    remaining_s_ = 0.0;
    traction_left_ = traction_right_ = 1.0;
  }
  const double driven_m = 0.5 * (std::abs(ground_left_m) + std::abs(ground_right_m));
  if (options_.slip_events_per_m <= 0.0 || driven_m <= 0.0) return;
  if (random_.uniform() >= options_.slip_events_per_m * driven_m) return;
  ++events_;
  const double span_s = options_.slip_duration_max_s - options_.slip_duration_min_s;
  last_duration_s_ = options_.slip_duration_min_s + span_s * random_.uniform();
  remaining_s_ = last_duration_s_;
  const double loss_span = options_.slip_fraction_max - options_.slip_traction_loss_min;
  auto loss = [&] { return options_.slip_traction_loss_min + loss_span * random_.uniform(); };
  if (random_.uniform() < options_.slip_both_wheels_probability) {
    traction_left_ = 1.0 - loss();
    traction_right_ = 1.0 - loss();
  } else if (random_.uniform() < 0.5) {
    traction_left_ = 1.0 - loss();
  } else {
    traction_right_ = 1.0 - loss();
  }
}

}  // namespace deltamap::sim
