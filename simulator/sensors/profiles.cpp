#include "simulator/sensors/profiles.h"

namespace deltamap::sim {

// Sources (docs/simulator.md has the full list and what each figure means):
//  [UMB]  J. Borenstein, L. Feng, "Measurement and Correction of Systematic Odometry Errors in
//         Mobile Robots", IEEE T-RA 12(6), 1996: type A (unequal wheel diameters, E_d) and
//         type B (uncertain effective wheel base, E_b) are the dominant systematic errors of a
//         differential drive and "stay almost constant over prolonged periods of time".
//  [CK]   K. S. Chong, L. Kleeman, "Accurate odometry and error modelling for a mobile robot",
//         ICRA 1997: non-systematic wheel travel error with variance proportional to the
//         distance rolled (σ ∝ √distance), the form of random_sigma_per_sqrt_m.
//  [I11]  Issue #11's P3-DX-like figures: wheel radii off by 0.3-0.4 %, 5 mm/√m random, frequent
//         slips; a laser with σ = 15 mm and 0.5 % dropouts.
//  [SPEC] /work/shared/specs/hal-protocols.md: TicksMM 128 on a P3-DX (an example ROS
//         configuration), P3-DX wheel base about 0.33 m, the LMS200's 8183 "no return" value.
//  [LMS]  SICK LMS200 Technical Description: mm mode, range resolution 10 mm, systematic error
//         typ. ±15 mm (1-8 m), statistical error (1σ) typ. 5 mm (≤ 8 m).
//  [YB]   C. Ye, J. Borenstein, "Characterization of a 2-D Laser Scanner for Mobile Robot
//         Obstacle Negotiation", ICRA 2002, pp. 2512-2518: the LMS200's mixed pixels (a spot
//         straddling an edge returns a range between the two surfaces).
//  [SICK] SICK support article "Measurement Errors LMSxxx": within one spot with a distance
//         change the output may be the average or the nearer distance, depending on the energy
//         each surface reflects; the LMS1xx manual: the spot is wider than the point spacing.
//  [PR]   S. Thrun, W. Burgard, D. Fox, Probabilistic Robotics, 2005, §6.3: the beam model's
//         p_short, an exponential over ranges short of the true one.
//  [ASM]  Our assumption, no published figure found: stated as such.

core::Result<EncoderOptions> odometryProfile(const std::string& name) {
  EncoderOptions o;
  if (name == "paper") {
    // The values every paper scenario file (config/single-robot.yaml, test1-3, demo) writes out.
    o.ticks_per_mm = 128.0;
    o.left_radius_error = 0.001;
    o.right_radius_error = -0.001;
    o.random_sigma_per_sqrt_m = 0.0005;
    o.slip_events_per_m = 0.01;
    o.slip_fraction_max = 0.1;
    o.slip_model = SlipModel::kStep;
    // The files' odometry.wheel_base_m 0.3315 over the dynamics' 0.33 (this quotient makes
    // 0.33 * (1 + e) == 0.3315 exactly in doubles).
    o.wheel_base_error = 0.0015 / 0.33;
    return o;
  }
  if (name == "p3dx" || name == "harsh") {
    const double k = name == "harsh" ? 2.0 : 1.0;  // harsh: twice p3dx
    o.ticks_per_mm = 128.0;                        // [SPEC]
    // [I11] radii off by 0.3-0.4 %, [UMB] type A: both tyres larger than nominal (the odometry
    // under-reports distance by about 0.35 %) and unequal (E_d = 1.001: the heading drifts
    // about 0.17°/m before the wheel-base error).
    o.left_radius_error = 0.004 * k;
    o.right_radius_error = 0.003 * k;
    // [UMB] type B: the effective wheel base lies somewhere across the tyres' contact patches;
    // 1 % of 0.33 m is 3.3 mm [ASM].
    o.wheel_base_error = 0.01 * k;
    o.random_sigma_per_sqrt_m = 0.005 * k;  // [I11] 5 mm/√m per wheel, [CK] form
    // Slips that last: [I11] "frequent"; one per 50 m driven (about one every 100 s at the
    // wander speed), 0.2-1 s of 5-30 % lost traction on one wheel or both [ASM]: at 0.5 m/s a
    // wheel loses 0.5-15 cm of travel per event, centimetres to decimetres [brief].
    o.slip_model = SlipModel::kTraction;
    o.slip_events_per_m = 0.02 * k;
    o.slip_duration_min_s = name == "harsh" ? 0.5 : 0.2;
    o.slip_duration_max_s = name == "harsh" ? 2.0 : 1.0;
    o.slip_traction_loss_min = name == "harsh" ? 0.1 : 0.05;
    o.slip_fraction_max = name == "harsh" ? 0.5 : 0.3;
    o.slip_both_wheels_probability = 0.5;
    return o;
  }
  return core::invalidArgument("encoders.profile: unknown profile '" + name +
                               "' (known: paper, p3dx, harsh)");
}

core::Result<LaserOptions> laserProfile(const std::string& name) {
  LaserOptions o;
  if (name == "paper") return o;  // the defaults: 1 cm noise, 0.1 % invalid beams
  if (name == "lms200" || name == "harsh") {
    const bool harsh = name == "harsh";
    o.range_unit_m = 0.001;                         // mm mode [SPEC]
    o.noise_sigma_m = harsh ? 0.015 : 0.005;        // [LMS] statistical 1σ typ.; harsh: [I11]
    o.range_bias_max_m = 0.015;                     // [LMS] systematic typ. ±15 mm
    o.invalid_probability = 0.001;                  // as the paper profile [ASM]
    o.dropout_probability = harsh ? 0.005 : 0.002;  // harsh: [I11] 0.5 %; lms200: [ASM]
    // Spot as wide as the 0.5° beam spacing [SICK: the LMS beam is wider than the point
    // spacing; the LMS200's own divergence figure is not in our sources, ASM].
    o.beam_divergence_rad = 0.0087;
    o.mixed_pixel_separation_m = 0.05;
    o.mixed_pixel_probability = harsh ? 0.7 : 0.5;       // [YB], [SICK]: between, or the nearer
    o.short_return_probability = harsh ? 0.003 : 0.001;  // [PR] form, rate [ASM]
    o.short_return_rate_per_m = 1.0;                     // [ASM]
    return o;
  }
  return core::invalidArgument("laser.profile: unknown profile '" + name +
                               "' (known: paper, lms200, harsh)");
}

std::vector<std::string> odometryProfileNames() { return {"paper", "p3dx", "harsh"}; }
std::vector<std::string> laserProfileNames() { return {"paper", "lms200", "harsh"}; }

}  // namespace deltamap::sim
