// Statistics of the named sensor profiles (simulator/sensors/profiles.h): odometry drift per
// metre and slips that last (wheel_slip.h), the laser's range noise, systematic offset,
// dropouts, mixed pixels at depth edges, spurious short returns and boxes (the fork-lift).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "simulator/dynamics/diff_drive.h"
#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/sensors/profiles.h"
#include "simulator/sensors/wheel_slip.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

EncoderOptions profile(const char* name) {
  auto p = odometryProfile(name);
  EXPECT_TRUE(p.isOk()) << p.status().toString();
  return *p;
}

// Dynamics + slip + encoders + firmware, driving a command profile; truth and odometry.
struct Chain {
  explicit Chain(const EncoderOptions& enc, std::uint64_t seed = 5)
      : drive(DiffDriveOptions{}, {}),
        encoders(enc, seed),
        slip(enc, seed + 1),
        firmware([&] {
          FirmwareOdometryOptions fw;
          fw.ticks_per_mm = enc.ticks_per_mm;
          fw.wheel_base_m = 0.33 * (1.0 + enc.wheel_base_error);
          fw.quantize_like_sip = false;
          return fw;
        }()),
        traction(enc.slip_model == SlipModel::kTraction) {}
  void step(double v, double w, double dt = 0.01) {
    drive.command(v, w);
    if (traction) drive.setTraction(slip.tractionLeft(), slip.tractionRight());
    const double l0 = drive.state().s_left_m, r0 = drive.state().s_right_m;
    drive.advance(dt, nullptr);
    if (traction) slip.step(dt, drive.state().s_left_m - l0, drive.state().s_right_m - r0);
    encoders.update(drive.state().wheelLeftM(), drive.state().wheelRightM());
    firmware.update(encoders.leftTicks(), encoders.rightTicks(), dt);
  }
  DiffDrive drive;
  WheelEncoders encoders;
  WheelSlip slip;
  FirmwareOdometry firmware;
  bool traction;
};

TEST(OdometryProfileTest, NamesAndUnknownProfiles) {
  for (const std::string& name : odometryProfileNames()) {
    auto p = odometryProfile(name);
    ASSERT_TRUE(p.isOk()) << name;
    EXPECT_TRUE(p->validate().isOk()) << name;
  }
  for (const std::string& name : laserProfileNames()) {
    auto p = laserProfile(name);
    ASSERT_TRUE(p.isOk()) << name;
    EXPECT_TRUE(p->validate().isOk()) << name;
  }
  EXPECT_FALSE(odometryProfile("pioneer").isOk());
  EXPECT_NE(laserProfile("lms291").status().message().find("lms200"), std::string::npos);
}

TEST(OdometryProfileTest, P3dxSystematicDriftPerMetreIsThePublishedBand) {
  EncoderOptions enc = profile("p3dx");
  enc.random_sigma_per_sqrt_m = 0.0;  // systematic part alone
  enc.slip_events_per_m = 0.0;
  Chain c(enc);
  for (int k = 0; k < 10000; ++k) c.step(0.5, 0.0);  // 100 s straight
  const double truth_m = std::hypot(c.drive.state().pose.x_m, c.drive.state().pose.y_m);
  ASSERT_GT(truth_m, 45.0);
  // Distance the odometry integrated (its path bends with the heading drift below).
  const double odo_m =
      0.5 * (c.encoders.leftTicks() + c.encoders.rightTicks()) / (1000.0 * enc.ticks_per_mm);
  // Radii 0.3-0.4 % large (issue #11): the odometry reports 0.3-0.4 % short.
  const double scale_error = odo_m / truth_m - 1.0;
  EXPECT_LT(scale_error, -0.003);
  EXPECT_GT(scale_error, -0.004);
  // E_d = 1.004 / 1.003: the odometry's heading drifts (0.1-0.3 °/m) while the truth drives
  // straight (UMBmark type A).
  const double drift_deg_per_m =
      std::abs(c.firmware.pose().theta_rad - c.drive.state().pose.theta_rad) * 180.0 / kPi /
      truth_m;
  EXPECT_GT(drift_deg_per_m, 0.1);
  EXPECT_LT(drift_deg_per_m, 0.3);
  // Type B: turning on the spot, the firmware's 1 % wider base reports 1 % less rotation.
  Chain turn(enc);
  for (int k = 0; k < 1000; ++k) turn.step(0.0, 0.6);
  const double truth_turn =
      0.5 * (turn.drive.state().s_right_m - turn.drive.state().s_left_m) / 0.165;
  const double odo_turn =
      0.5 * (turn.encoders.rightTicks() - turn.encoders.leftTicks()) / 128000.0 / (0.165 * 1.01);
  EXPECT_NEAR(odo_turn / truth_turn - 1.0, -0.01 - 0.0035, 0.002);
}

TEST(OdometryProfileTest, RandomWheelErrorGrowsWithTheSquareRootOfDistance) {
  // Per wheel 5 mm/√m (issue #11): the error of many 4 m runs has σ ≈ 10 mm, of 1 m runs 5 mm.
  EncoderOptions enc = profile("p3dx");
  enc.left_radius_error = enc.right_radius_error = 0.0;
  enc.slip_events_per_m = 0.0;
  for (double length_m : {1.0, 4.0}) {
    double sum = 0.0, sum2 = 0.0;
    const int runs = 600;
    for (int r = 0; r < runs; ++r) {
      WheelEncoders e(enc, 100 + r);
      const int steps = static_cast<int>(length_m / 0.005);
      for (int k = 1; k <= steps; ++k) e.update(0.005 * k, 0.005 * k);
      const double err = e.leftTicks() / 128000.0 - length_m;
      sum += err;
      sum2 += err * err;
    }
    const double mean = sum / runs;
    const double sigma = std::sqrt(sum2 / runs - mean * mean);
    EXPECT_NEAR(sigma, 0.005 * std::sqrt(length_m), 0.0008 * std::sqrt(length_m)) << length_m;
    EXPECT_NEAR(mean, 0.0, 4.0 * sigma / std::sqrt(double(runs)));
  }
}

TEST(WheelSlipTest, SlipsLastAndCostCentimetresToDecimetres) {
  const EncoderOptions enc = profile("p3dx");
  Chain c(enc, 9);
  std::vector<double> durations, losses;
  std::uint64_t seen_events = 0;
  double spin_at_start = 0.0;
  bool was = false;
  for (int k = 0; k < 400000; ++k) {  // 4000 s at 0.5 m/s: 2 km, about 40 slips
    c.step(0.5, 0.0);
    const DiffDriveState& st = c.drive.state();
    const double spin = st.spin_left_m + st.spin_right_m;
    if (c.slip.slipping() && !was) spin_at_start = spin;
    if (!c.slip.slipping() && was) losses.push_back(spin - spin_at_start);
    if (c.slip.events() != seen_events) {
      seen_events = c.slip.events();
      durations.push_back(c.slip.lastDurationS());
    }
    was = c.slip.slipping();
  }
  const double driven_m = 0.5 * (c.drive.state().s_left_m + c.drive.state().s_right_m);
  ASSERT_GT(driven_m, 1900.0);
  // 0.02 events per metre: 38 expected, Poisson σ ≈ 6.
  EXPECT_GT(c.slip.events(), 20u);
  EXPECT_LT(c.slip.events(), 60u);
  ASSERT_FALSE(durations.empty());
  for (double d : durations) {
    EXPECT_GE(d, 0.2);
    EXPECT_LE(d, 1.0);
  }
  // Lost traction for the whole duration: the time spent slipping is the sum of the durations.
  double total = 0.0;
  for (double d : durations) total += d;
  EXPECT_NEAR(c.slip.slippingSeconds(), total, 0.02 * durations.size() + 1.1);
  // What the wheels turned beyond what they rolled: 0.5-15 cm per wheel per event at 0.5 m/s.
  ASSERT_GT(losses.size(), 10u);
  for (double l : losses) {
    EXPECT_GT(l, 0.003) << "a slip that costs nothing";
    EXPECT_LT(l, 0.5);
  }
  std::sort(losses.begin(), losses.end());
  const double median = losses[losses.size() / 2];
  EXPECT_GT(median, 0.01);
  EXPECT_LT(median, 0.2);
  // The encoders counted the slips: the odometry's distance exceeds the ground's by about the
  // slips' total (the radius error takes 0.35 % off it).
  const double odo_m =
      0.5 * (c.encoders.leftTicks() + c.encoders.rightTicks()) / (1000.0 * enc.ticks_per_mm);
  double total_loss = 0.0;
  for (double l : losses) total_loss += l;
  EXPECT_NEAR(odo_m * 1.0035 - driven_m, 0.5 * total_loss, 0.1 + 0.05 * total_loss);
}

TEST(WheelSlipTest, FullTractionKeepsTheStateBitForBit) {
  // traction = 1: the base moves exactly as without the slip model, nothing spins.
  DiffDrive a(DiffDriveOptions{}, {}), b(DiffDriveOptions{}, {});
  for (int k = 0; k < 3000; ++k) {
    const double w = std::sin(0.01 * k);
    a.command(0.6, w);
    b.command(0.6, w);
    b.setTraction(1.0, 1.0);
    a.advance(0.01, nullptr);
    b.advance(0.01, nullptr);
  }
  EXPECT_EQ(a.state().pose.x_m, b.state().pose.x_m);
  EXPECT_EQ(a.state().pose.theta_rad, b.state().pose.theta_rad);
  EXPECT_EQ(a.state().s_left_m, b.state().wheelLeftM());
  EXPECT_EQ(b.state().spin_left_m, 0.0);
  EXPECT_EQ(a.reinitCount(), b.reinitCount());
  // A slipping left wheel: the base turns left of the command less, the tread turned more.
  DiffDrive c(DiffDriveOptions{}, {});
  c.command(0.5, 0.0);
  for (int k = 0; k < 200; ++k) c.advance(0.01, nullptr);
  c.setTraction(0.7, 1.0);
  for (int k = 0; k < 100; ++k) c.advance(0.01, nullptr);
  EXPECT_GT(c.state().pose.theta_rad, 0.05);  // the right wheel pushed further: a left turn
  EXPECT_GT(c.state().spin_left_m, 0.1);
  EXPECT_EQ(c.state().spin_right_m, 0.0);
}

TEST(WheelSlipTest, HarshIsTwiceP3dxWithLongerSlips) {
  const EncoderOptions p = profile("p3dx"), h = profile("harsh");
  EXPECT_DOUBLE_EQ(h.left_radius_error, 2.0 * p.left_radius_error);
  EXPECT_DOUBLE_EQ(h.random_sigma_per_sqrt_m, 2.0 * p.random_sigma_per_sqrt_m);
  EXPECT_DOUBLE_EQ(h.slip_events_per_m, 2.0 * p.slip_events_per_m);
  EXPECT_GT(h.slip_duration_max_s, p.slip_duration_max_s);
  // Driving straight without slips, the odometry's distance error grows with the profile:
  // paper's radii cancel (+0.1 %, -0.1 %), p3dx's add up (0.35 %), harsh's are twice that.
  auto run = [](EncoderOptions enc, bool slips, double* slipping_s) {
    if (!slips) enc.slip_events_per_m = 0.0;
    Chain c(enc, 21);
    for (int k = 0; k < 100000; ++k) c.step(0.5, 0.0);  // 500 m
    *slipping_s = c.slip.slippingSeconds();
    const double odo_m =
        0.5 * (c.encoders.leftTicks() + c.encoders.rightTicks()) / (1000.0 * enc.ticks_per_mm);
    return std::abs(odo_m - 0.5 * (c.drive.state().s_left_m + c.drive.state().s_right_m));
  };
  double unused = 0.0, slipping_p = 0.0, slipping_h = 0.0;
  const double epaper = run(profile("paper"), false, &unused);
  const double ep = run(p, false, &unused), eh = run(h, false, &unused);
  EXPECT_GT(ep, 1.5);  // 0.35 % of 500 m
  EXPECT_GT(ep, 5.0 * epaper);
  EXPECT_NEAR(eh, 2.0 * ep, 0.1 * ep);
  // With slips: harsh spends about four times as long slipping (twice the events, each twice
  // as long).
  run(p, true, &slipping_p);
  run(h, true, &slipping_h);
  EXPECT_GT(slipping_p, 1.0);
  EXPECT_GT(slipping_h, 2.5 * slipping_p);
}

World roomWorld() {
  Layout layout;
  layout.width_m = 10.0;
  layout.height_m = 6.0;
  layout.resolution_m = 0.05;
  layout.outer_wall_thickness_m = 0.2;
  return *World::create(layout, 1);
}

LaserOptions laser(const char* name) {
  auto p = laserProfile(name);
  EXPECT_TRUE(p.isOk());
  LaserOptions o = *p;
  o.mount_x_m = 0.0;
  return o;
}

TEST(LaserProfileTest, PaperProfileIsTheDefaultLaser) {
  const LaserOptions p = laser("paper"), d;
  EXPECT_EQ(p.noise_sigma_m, d.noise_sigma_m);
  EXPECT_EQ(p.invalid_probability, d.invalid_probability);
  EXPECT_EQ(p.range_bias_max_m, 0.0);
  EXPECT_EQ(p.dropout_probability, 0.0);
  EXPECT_EQ(p.beam_divergence_rad, 0.0);
  EXPECT_EQ(p.short_return_probability, 0.0);
}

TEST(LaserProfileTest, Lms200NoiseSigmaAndSystematicOffsetAreTheDatasheets) {
  const World world = roomWorld();
  LaserOptions o = laser("lms200");
  o.dropout_probability = o.short_return_probability = o.invalid_probability = 0.0;
  std::vector<double> biases;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    LaserModel model(o, seed);
    EXPECT_LE(std::abs(model.rangeBiasM()), 0.015);
    biases.push_back(model.rangeBiasM());
    double sum = 0.0, sum2 = 0.0;
    int n = 0;
    core::Scan scan;
    for (int k = 0; k < 20; ++k) {
      model.simulate(world.truth(), {4.0, 3.0, kPi / 2}, nullptr, 0, k, &scan);
      for (int i = 60; i <= 120; ++i) {  // the wall at y = 5.8, 2.8 m ahead, no edges
        const double d = 2.8 / std::sin(kPi / 2 + scan.angle(i));
        ASSERT_TRUE(scan.hasReturn(i));
        const double e = scan.ranges_m[i] - d;
        sum += e;
        sum2 += e * e;
        ++n;
      }
    }
    const double mean = sum / n, sigma = std::sqrt(sum2 / n - mean * mean);
    EXPECT_NEAR(mean, model.rangeBiasM(), 0.001) << seed;  // the offset, the same every beam
    EXPECT_NEAR(sigma, 0.005, 0.0008) << seed;             // 5 mm statistical 1σ
  }
  // The offsets spread over ±15 mm (uniform: σ 8.7 mm), not all one value.
  const auto [lo, hi] = std::minmax_element(biases.begin(), biases.end());
  EXPECT_GT(*hi - *lo, 0.01);
}

TEST(LaserProfileTest, HarshDropoutsAreHalfAPercentOfBeams) {
  const World world = roomWorld();
  LaserOptions o = laser("harsh");
  o.invalid_probability = 0.0;
  o.short_return_probability = 0.0;
  o.beam_divergence_rad = 0.0;
  LaserModel model(o, 3);
  core::Scan scan;
  int overflow = 0, beams = 0;
  for (int k = 0; k < 200; ++k) {
    model.simulate(world.truth(), {5.0, 3.0, 0.3 * k}, nullptr, 0, k, &scan);
    for (int i = 0; i < scan.beam_count; ++i) {
      overflow += scan.flags[i] == core::kBeamOverflow;  // every wall is within 8 m
      ++beams;
    }
  }
  EXPECT_EQ(static_cast<std::uint64_t>(overflow), model.counters().dropouts);
  const double rate = static_cast<double>(overflow) / beams;  // 36200 beams: σ of rate 0.04 %
  EXPECT_GT(rate, 0.004);
  EXPECT_LT(rate, 0.006);
}

TEST(LaserProfileTest, MixedPixelsAtADepthEdgeLieBetweenTheSurfaces) {
  const World world = roomWorld();
  // A box 2 m ahead in front of the wall 5.8 m ahead: two depth edges.
  const BoxObstacle box{4.0, 3.0 + 2.0 + 0.3, 0.0, 0.5, 0.3};
  auto between = [&](const LaserOptions& o, int* straddling) {
    LaserModel model(o, 4);
    core::Scan scan;
    int count = 0;
    for (int k = 0; k < 100; ++k) {
      // Small heading steps move the edges through the beams.
      model.simulate(world.truth(), {4.0, 3.0, kPi / 2 + 0.0005 * k}, nullptr, 0, &box, 1, k,
                     &scan);
      for (int i = 0; i < scan.beam_count; ++i) {
        if (!scan.hasReturn(i)) continue;
        const double a = kPi / 2 + 0.0005 * k + scan.angle(i);
        if (std::abs(a - kPi / 2) > 0.5) continue;  // beams to the wall at y = 5.8
        const double wall = 2.8 / std::sin(a);
        const double face = 2.0 / std::sin(a);
        const double r = scan.ranges_m[i];
        if (r > face + 0.1 && r < wall - 0.1) ++count;
      }
    }
    *straddling = static_cast<int>(model.counters().mixed_pixels);
    return count;
  };
  LaserOptions o = laser("lms200");
  o.beam_count = 361;
  o.noise_sigma_m = 0.0;
  o.range_bias_max_m = 0.0;
  o.dropout_probability = o.short_return_probability = o.invalid_probability = 0.0;
  int straddling = 0;
  const int mixed = between(o, &straddling);
  // Two edges per scan, each straddled by about one beam of 0.5° with a 0.5° spot.
  EXPECT_GT(straddling, 100);
  EXPECT_LT(straddling, 400);
  EXPECT_GT(mixed, 30);          // about half of them mix the two echoes
  EXPECT_LT(mixed, straddling);  // the others return one surface
  LaserOptions thin = o;
  thin.beam_divergence_rad = 0.0;
  int none = 0;
  EXPECT_EQ(between(thin, &none), 0);
  EXPECT_EQ(none, 0);
}

TEST(LaserProfileTest, SpuriousShortReturnsAreShortAndAtTheirRate) {
  const World world = roomWorld();
  LaserOptions o = laser("paper");
  o.noise_sigma_m = 0.0;
  o.invalid_probability = 0.0;
  o.short_return_probability = 0.01;
  LaserModel model(o, 6);
  LaserOptions clean = o;
  clean.short_return_probability = 0.0;
  LaserModel reference(clean, 6);
  core::Scan scan, ref;
  int shorter = 0, beams = 0;
  for (int k = 0; k < 100; ++k) {
    const core::Pose2 pose{5.0, 3.0, 0.1 * k};
    model.simulate(world.truth(), pose, nullptr, 0, k, &scan);
    reference.simulate(world.truth(), pose, nullptr, 0, k, &ref);
    for (int i = 0; i < scan.beam_count; ++i) {
      ++beams;
      ASSERT_LE(scan.ranges_m[i], ref.ranges_m[i] + 1e-6);
      if (scan.ranges_m[i] < ref.ranges_m[i] - 0.02) ++shorter;
    }
  }
  EXPECT_GE(model.counters().short_returns, static_cast<std::uint64_t>(shorter));
  EXPECT_GT(shorter, 0.6 * 0.01 * beams);
  EXPECT_LT(shorter, 1.4 * 0.01 * beams);
}

TEST(LaserModelTest, BoxesAreSeenAtTheirFaces) {
  const World world = roomWorld();
  LaserOptions o = laser("paper");
  o.noise_sigma_m = 0.0;
  o.invalid_probability = 0.0;
  LaserModel model(o, 1);
  // A fork-lift box turned 90°: 1.2 m long along y, 0.8 m wide along x, its near face 1.5 m
  // ahead of a laser looking along +x.
  const BoxObstacle box{2.0 + 1.5 + 0.4, 3.0, kPi / 2, 0.6, 0.4};
  core::Scan scan;
  model.simulate(world.truth(), {2.0, 3.0, 0.0}, nullptr, 0, &box, 1, 0, &scan);
  EXPECT_NEAR(scan.ranges_m[90], 1.5, 0.002);
  EXPECT_NEAR(rayBoxDistance(2.0, 3.0, 1.0, 0.0, box), 1.5, 1e-9);
  EXPECT_LT(rayBoxDistance(2.0, 3.0, -1.0, 0.0, box), 0.0);
  EXPECT_EQ(rayBoxDistance(3.9, 3.0, 0.0, 1.0, box), 0.0);  // from inside
  // Beams past the box's side reach the far wall (x = 9.8).
  const double a = scan.angle(40);  // -50°
  EXPECT_NEAR(scan.ranges_m[40], std::min(7.8 / std::cos(a), 2.8 / std::abs(std::sin(a))), 0.002);
}

}  // namespace
}  // namespace deltamap::sim
