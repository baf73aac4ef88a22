#pragma once

#include <cstdint>

#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/sim_random.h"

namespace deltamap::sim {

// Slip events that last (EncoderOptions with SlipModel::kTraction): a seeded random process
// that, per physics step, says how much of each wheel's turning reaches the ground. A slip
// starts with probability slip_events_per_m per metre the base drives, lasts a uniform
// slip_duration_min_s..max_s, and costs one wheel (or, with slip_both_wheels_probability, both)
// a traction loss drawn uniformly in [slip_traction_loss_min, slip_fraction_max]: the wheel
// turns (the encoder counts it) while its contact point moves only (1 - loss) as far. The
// dynamics apply the traction (DiffDrive::setTraction), so truth and odometry part by
// centimetres to decimetres per event. Never allocates.
class WheelSlip {
 public:
  WheelSlip(const EncoderOptions& options, std::uint64_t seed);

  // Advances dt_s seconds during which the wheels' contact points moved ground_left_m and
  // ground_right_m; ends a slip that has run its time and may start a new one. The traction
  // factors then hold for the next step.
  void step(double dt_s, double ground_left_m, double ground_right_m);
  // Share of each wheel's turning that moves its contact point (1: full traction).
  double tractionLeft() const { return traction_left_; }
  double tractionRight() const { return traction_right_; }
  bool slipping() const { return remaining_s_ > 0.0; }
  // Slip events started so far and the simulated seconds spent slipping.
  std::uint64_t events() const { return events_; }
  double slippingSeconds() const { return slipping_s_; }
  // Duration drawn for the latest slip (seconds; 0 before the first).
  double lastDurationS() const { return last_duration_s_; }

 private:
  EncoderOptions options_;
  SimRandom random_;
  double traction_left_ = 1.0;
  double traction_right_ = 1.0;
  double remaining_s_ = 0.0;
  double last_duration_s_ = 0.0;
  double slipping_s_ = 0.0;
  std::uint64_t events_ = 0;
};

}  // namespace deltamap::sim
