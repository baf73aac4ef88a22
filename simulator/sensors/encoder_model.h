#pragma once

#include <cstdint>

#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "simulator/sensors/sim_random.h"

namespace deltamap::sim {

// How wheel slip is simulated.
enum class SlipModel {
  // The paper's scenarios (and today's configs): a slip acts on one wheel's encoder count for
  // one physics step (the wheel spins up to slip_fraction_max further than it rolled).
  kStep,
  // Lost traction that lasts (simulator/sensors/wheel_slip.h): for slip_duration_min_s to
  // slip_duration_max_s one or both wheels transmit only (1 - loss) of their turning to the
  // ground, loss uniform in [slip_traction_loss_min, slip_fraction_max]. The base really moves
  // less (the dynamics apply the traction) while the encoders count the wheels' turning.
  kTraction,
};

// Wheel encoder error model. Systematic errors are what UMBmark (Borenstein & Feng 1996) calls
// type A/B: unequal wheel radii and an uncertain wheel base; random errors are per-metre noise
// (variance growing with distance rolled, as in Chong & Kleeman 1997) and slip events.
struct EncoderOptions {
  double ticks_per_mm = 128.0;           // TicksMM: ticks per mm of nominal wheel travel
  double left_radius_error = 0.0;        // true radius / nominal radius - 1 (left wheel)
  double right_radius_error = 0.0;       // same for the right wheel
  double random_sigma_per_sqrt_m = 0.0;  // std. dev. of a wheel's travel error per √m rolled
  double slip_events_per_m = 0.0;        // mean slip events per metre (kStep: per wheel rolled;
                                         // kTraction: per metre the base drives)
  double slip_fraction_max = 0.0;        // kStep: a slip loses up to this fraction of the step's
                                         // travel; kTraction: the largest traction loss of a slip
  SlipModel slip_model = SlipModel::kStep;
  double slip_duration_min_s = 0.2;  // kTraction: a slip lasts uniformly min..max
  double slip_duration_max_s = 1.0;
  double slip_traction_loss_min = 0.05;       // kTraction: smallest traction loss of a slip
  double slip_both_wheels_probability = 0.5;  // kTraction: both wheels slip (else one of them)
  // UMBmark type B: the firmware's wheel base / the true one - 1. The scenario derives
  // odometry.wheel_base_m from it unless the odometry section gives the wheel base itself.
  double wheel_base_error = 0.0;
  core::Status validate() const;
};

// Turns the true distance rolled by each wheel into integer encoder counts with the errors
// of EncoderOptions (counts are cumulative, as in the ARCOS ENCODERpac).
class WheelEncoders {
 public:
  WheelEncoders(const EncoderOptions& options, std::uint64_t seed);
  // Feeds the cumulative true ground travel of each wheel (metres) since start.
  void update(double s_left_true_m, double s_right_true_m);
  std::int64_t leftTicks() const { return left_ticks_; }
  std::int64_t rightTicks() const { return right_ticks_; }
  const EncoderOptions& options() const { return options_; }

 private:
  double wheelTicks(double ds_true_m, double radius_error);

  EncoderOptions options_;
  SimRandom random_;
  double last_left_m_ = 0.0, last_right_m_ = 0.0;
  double left_acc_ = 0.0, right_acc_ = 0.0;  // fractional tick accumulators
  std::int64_t left_ticks_ = 0, right_ticks_ = 0;
};

// Firmware parameters of the odometry integration.
struct FirmwareOdometryOptions {
  double ticks_per_mm = 128.0;    // the firmware's TicksMM (nominal)
  double wheel_base_m = 0.33;     // the firmware's wheel base (2 / DiffConvFactor on a real P3-DX)
  bool quantize_like_sip = true;  // report x, y in whole mm and heading in 2π/4096 steps
  core::Status validate() const;
};

// Dead reckoning from encoder counts as the P2OS/ARCOS firmware does it: per controller
// cycle, left/right travel from the tick deltas, heading change (R − L) / wheel base, position
// advanced along the mid-cycle heading. The pose is in the odometry frame (0, 0, 0 at start).
class FirmwareOdometry {
 public:
  explicit FirmwareOdometry(const FirmwareOdometryOptions& options);
  // One controller cycle of dt_s seconds with the current cumulative counts.
  void update(std::int64_t left_ticks, std::int64_t right_ticks, double dt_s);
  // Full-precision internal pose.
  const core::Pose2& pose() const { return pose_; }
  // The sample as a SIP reports it (quantised when configured), stamped.
  core::Odometry sample(core::TimestampUs stamp_us) const;

 private:
  FirmwareOdometryOptions options_;
  core::Pose2 pose_;
  std::int64_t last_left_ = 0, last_right_ = 0;
  bool primed_ = false;
  double v_mps_ = 0.0, w_radps_ = 0.0;
};

}  // namespace deltamap::sim
