#include "simulator/batch_runner/scenario.h"

#include <cmath>
#include <filesystem>
#include <set>

#include "simulator/sensors/profiles.h"

namespace deltamap::sim {
namespace {

using core::invalidArgument;
using core::Status;

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

Status checkKeys(const YAML::Node& n, const std::set<std::string>& allowed,
                 const std::string& what) {
  if (!n.IsMap()) return invalidArgument(what + ": expected a mapping");
  for (const auto& kv : n) {
    const std::string key = kv.first.as<std::string>();
    if (allowed.count(key) == 0) return invalidArgument(what + ": unknown key '" + key + "'");
  }
  return Status::ok();
}

template <typename T>
void read(const YAML::Node& n, const char* key, T* out) {
  if (n[key]) *out = n[key].as<T>();
}

// Gives robots with `start: auto` the layout's start pose of their index.
Status resolveAutoStarts(Scenario* s) {
  for (std::size_t i = 0; i < s->robots.size(); ++i) {
    RobotSpec& r = s->robots[i];
    if (!r.start_auto) continue;
    if (i >= s->layout.start_poses.size()) {
      return invalidArgument("scenario.robots[" + std::to_string(i) +
                             "].start: auto, but layout '" + s->layout.name + "' gives " +
                             std::to_string(s->layout.start_poses.size()) + " start poses");
    }
    r.start = s->layout.start_poses[i];
  }
  return Status::ok();
}

Status parseSection(const YAML::Node& n, const std::string& what,
                    const std::set<std::string>& keys) {
  return checkKeys(n, keys, what);
}

Status parseRobots(const YAML::Node& list, Scenario* s) {
  if (!list.IsSequence() || list.size() == 0) {
    return invalidArgument("scenario.robots: expected a non-empty list");
  }
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string what = "scenario.robots[" + std::to_string(i) + "]";
    const YAML::Node r = list[i];
    Status k =
        checkKeys(r, {"name", "start", "brain", "role", "clock_offset_s", "brain_options"}, what);
    if (!k) return k;
    RobotSpec spec;
    spec.name = "r" + std::to_string(i + 1);
    read(r, "name", &spec.name);
    if (r["start"] && r["start"].IsScalar() && r["start"].as<std::string>() == "auto") {
      spec.start_auto = true;
    } else {
      if (!r["start"] || !r["start"].IsSequence() || r["start"].size() != 3) {
        return invalidArgument(what + ".start: expected [x_m, y_m, theta_deg] or auto");
      }
      spec.start = {r["start"][0].as<double>(), r["start"][1].as<double>(),
                    core::normalizeAngle(r["start"][2].as<double>() * kDegToRad)};
    }
    read(r, "brain", &spec.brain);
    read(r, "clock_offset_s", &spec.clock_offset_s);
    if (const YAML::Node role = r["role"]) {
      Status rk = checkKeys(role, {"delta_mapping", "send_maps", "receive_maps"}, what + ".role");
      if (!rk) return rk;
      read(role, "delta_mapping", &spec.role.delta_mapping);
      read(role, "send_maps", &spec.role.send_maps);
      read(role, "receive_maps", &spec.role.receive_maps);
    }
    if (r["brain_options"]) spec.brain_options = r["brain_options"];
    s->robots.push_back(spec);
  }
  return Status::ok();
}

core::Result<Scenario> parseUnchecked(const YAML::Node& root, const std::string& base_dir) {
  const YAML::Node n = root.IsMap() && root["scenario"] ? root["scenario"] : root;
  Status k = checkKeys(n,
                       {"name",
                        "seed",
                        "runs",
                        "duration_s",
                        "output_dir",
                        "layout",
                        "physics_dt_s",
                        "odometry_period_s",
                        "record_period_s",
                        "acceptance_period_s",
                        "snapshot_period_s",
                        "trace_png_scale",
                        "forklift",
                        "network",
                        "dynamics",
                        "encoders",
                        "odometry",
                        "laser",
                        "time_map",
                        "robots"},
                       "scenario");
  if (!k) return k;
  Scenario s;
  read(n, "name", &s.name);
  read(n, "seed", &s.seed);
  read(n, "runs", &s.runs);
  read(n, "duration_s", &s.duration_s);
  read(n, "output_dir", &s.output_dir);
  read(n, "physics_dt_s", &s.physics_dt_s);
  read(n, "odometry_period_s", &s.odometry_period_s);
  read(n, "record_period_s", &s.record_period_s);
  read(n, "acceptance_period_s", &s.acceptance_period_s);
  read(n, "snapshot_period_s", &s.snapshot_period_s);
  read(n, "trace_png_scale", &s.trace_png_scale);

  s.layout = defaultLayout();
  if (const YAML::Node l = n["layout"]) {
    if (l.IsScalar()) {
      const std::string v = l.as<std::string>();
      if (v != "default") {
        std::filesystem::path p = v;
        if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
        auto layout = loadLayoutFile(p.string());
        if (!layout) return layout.status();
        s.layout = *layout;
      }
    } else {
      auto layout = parseLayout(l, base_dir);
      if (!layout) return layout.status();
      s.layout = *layout;
    }
  }
  if (const YAML::Node f = n["forklift"]) {
    Status fk = parseSection(
        f, "scenario.forklift",
        {"period_s", "start_s", "clearance_m", "add_probability", "mode", "speed_mps",
         "approach_speed_mps", "turn_rate_radps", "dwell_s", "dock_dwell_s", "robot_margin_m",
         "max_wait_s", "body_length_m", "body_width_m", "fork_length_m"});
    if (!fk) return fk;
    read(f, "period_s", &s.forklift.period_s);
    read(f, "start_s", &s.forklift.start_s);
    read(f, "clearance_m", &s.forklift.clearance_m);
    read(f, "add_probability", &s.forklift.add_probability);
    if (f["mode"]) {
      const std::string m = f["mode"].as<std::string>();
      if (m == "auto") {
        s.forklift.mode = ForkliftMode::kAuto;
      } else if (m == "body") {
        s.forklift.mode = ForkliftMode::kBody;
      } else if (m == "teleport") {
        s.forklift.mode = ForkliftMode::kTeleport;
      } else {
        return invalidArgument("scenario.forklift.mode: expected auto, body or teleport, got '" +
                               m + "'");
      }
    }
    read(f, "speed_mps", &s.forklift.speed_mps);
    read(f, "approach_speed_mps", &s.forklift.approach_speed_mps);
    read(f, "turn_rate_radps", &s.forklift.turn_rate_radps);
    read(f, "dwell_s", &s.forklift.dwell_s);
    read(f, "dock_dwell_s", &s.forklift.dock_dwell_s);
    read(f, "robot_margin_m", &s.forklift.robot_margin_m);
    read(f, "max_wait_s", &s.forklift.max_wait_s);
    read(f, "body_length_m", &s.forklift.geometry.body_length_m);
    read(f, "body_width_m", &s.forklift.geometry.body_width_m);
    read(f, "fork_length_m", &s.forklift.geometry.fork_length_m);
  }
  if (const YAML::Node net = n["network"]) {
    Status nk = parseSection(net, "scenario.network",
                             {"latency_s", "jitter_s", "loss_probability", "max_message_bytes"});
    if (!nk) return nk;
    read(net, "latency_s", &s.network.default_link.latency_s);
    read(net, "jitter_s", &s.network.default_link.jitter_s);
    read(net, "loss_probability", &s.network.default_link.loss_probability);
    read(net, "max_message_bytes", &s.network.max_message_bytes);
  }
  if (const YAML::Node d = n["dynamics"]) {
    Status dk = parseSection(d, "scenario.dynamics",
                             {"wheel_base_m", "motor_time_constant_s", "max_accel_mps2",
                              "max_decel_mps2", "max_wheel_speed_mps", "robot_radius_m"});
    if (!dk) return dk;
    read(d, "wheel_base_m", &s.dynamics.wheel_base_m);
    read(d, "motor_time_constant_s", &s.dynamics.motor_time_constant_s);
    read(d, "max_accel_mps2", &s.dynamics.max_accel_mps2);
    read(d, "max_decel_mps2", &s.dynamics.max_decel_mps2);
    read(d, "max_wheel_speed_mps", &s.dynamics.max_wheel_speed_mps);
    read(d, "robot_radius_m", &s.dynamics.robot_radius_m);
  }
  if (const YAML::Node e = n["encoders"]) {
    Status ek = parseSection(
        e, "scenario.encoders",
        {"profile", "ticks_per_mm", "left_radius_error", "right_radius_error",
         "random_sigma_per_sqrt_m", "slip_events_per_m", "slip_fraction_max", "slip_model",
         "slip_duration_min_s", "slip_duration_max_s", "slip_traction_loss_min",
         "slip_both_wheels_probability", "wheel_base_error"});
    if (!ek) return ek;
    if (e["profile"]) {
      auto profile = odometryProfile(e["profile"].as<std::string>());
      if (!profile) return profile.status();
      s.encoders = *profile;
    }
    read(e, "ticks_per_mm", &s.encoders.ticks_per_mm);
    read(e, "left_radius_error", &s.encoders.left_radius_error);
    read(e, "right_radius_error", &s.encoders.right_radius_error);
    read(e, "random_sigma_per_sqrt_m", &s.encoders.random_sigma_per_sqrt_m);
    read(e, "slip_events_per_m", &s.encoders.slip_events_per_m);
    read(e, "slip_fraction_max", &s.encoders.slip_fraction_max);
    if (e["slip_model"]) {
      const std::string m = e["slip_model"].as<std::string>();
      if (m == "step") {
        s.encoders.slip_model = SlipModel::kStep;
      } else if (m == "traction") {
        s.encoders.slip_model = SlipModel::kTraction;
      } else {
        return invalidArgument(
            "scenario.encoders.slip_model: expected 'step' or 'traction', got '" + m + "'");
      }
    }
    read(e, "slip_duration_min_s", &s.encoders.slip_duration_min_s);
    read(e, "slip_duration_max_s", &s.encoders.slip_duration_max_s);
    read(e, "slip_traction_loss_min", &s.encoders.slip_traction_loss_min);
    read(e, "slip_both_wheels_probability", &s.encoders.slip_both_wheels_probability);
    read(e, "wheel_base_error", &s.encoders.wheel_base_error);
  }
  // The firmware's wheel base: the true one with the profile's type B error, unless the
  // odometry section says it (the paper's files do).
  s.odometry.wheel_base_m = s.dynamics.wheel_base_m * (1.0 + s.encoders.wheel_base_error);
  s.odometry.ticks_per_mm = s.encoders.ticks_per_mm;
  if (const YAML::Node o = n["odometry"]) {
    Status ok =
        parseSection(o, "scenario.odometry", {"ticks_per_mm", "wheel_base_m", "quantize_like_sip"});
    if (!ok) return ok;
    read(o, "ticks_per_mm", &s.odometry.ticks_per_mm);
    read(o, "wheel_base_m", &s.odometry.wheel_base_m);
    read(o, "quantize_like_sip", &s.odometry.quantize_like_sip);
  }
  if (const YAML::Node l = n["laser"]) {
    Status lk = parseSection(
        l, "scenario.laser",
        {"profile", "beam_count", "fov_deg", "range_max_m", "range_min_m", "range_unit_m",
         "noise_sigma_m", "invalid_probability", "rate_hz", "mount_x_m", "mount_y_m",
         "mount_theta_deg", "range_bias_max_m", "dropout_probability", "beam_divergence_rad",
         "mixed_pixel_separation_m", "mixed_pixel_probability", "short_return_probability",
         "short_return_rate_per_m"});
    if (!lk) return lk;
    if (l["profile"]) {
      auto profile = laserProfile(l["profile"].as<std::string>());
      if (!profile) return profile.status();
      s.laser = *profile;
    }
    read(l, "beam_count", &s.laser.beam_count);
    read(l, "fov_deg", &s.laser.fov_deg);
    read(l, "range_max_m", &s.laser.range_max_m);
    read(l, "range_min_m", &s.laser.range_min_m);
    read(l, "range_unit_m", &s.laser.range_unit_m);
    read(l, "noise_sigma_m", &s.laser.noise_sigma_m);
    read(l, "invalid_probability", &s.laser.invalid_probability);
    read(l, "rate_hz", &s.laser.rate_hz);
    read(l, "mount_x_m", &s.laser.mount_x_m);
    read(l, "mount_y_m", &s.laser.mount_y_m);
    if (l["mount_theta_deg"])
      s.laser.mount_theta_rad = l["mount_theta_deg"].as<double>() * kDegToRad;
    read(l, "range_bias_max_m", &s.laser.range_bias_max_m);
    read(l, "dropout_probability", &s.laser.dropout_probability);
    read(l, "beam_divergence_rad", &s.laser.beam_divergence_rad);
    read(l, "mixed_pixel_separation_m", &s.laser.mixed_pixel_separation_m);
    read(l, "mixed_pixel_probability", &s.laser.mixed_pixel_probability);
    read(l, "short_return_probability", &s.laser.short_return_probability);
    read(l, "short_return_rate_per_m", &s.laser.short_return_rate_per_m);
  }
  if (const YAML::Node t = n["time_map"]) {
    Status tk = parseSection(t, "scenario.time_map", {"forgetting_time_s"});
    if (!tk) return tk;
    read(t, "forgetting_time_s", &s.time_map.forgetting_time_s);
  }
  if (!n["robots"]) return invalidArgument("scenario.robots: missing");
  Status rs = parseRobots(n["robots"], &s);
  if (!rs) return rs;
  Status starts = resolveAutoStarts(&s);
  if (!starts) return starts;
  s.forklift.robot_radius_m = s.dynamics.robot_radius_m;
  Status v = s.validate();
  if (!v) return v;
  return s;
}

}  // namespace

Status Scenario::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (runs < 1 || runs > 1000) return invalidArgument("scenario.runs: must be in [1, 1000]");
  if (!positive(duration_s) || duration_s > 30.0 * 86400.0) {
    return invalidArgument("scenario.duration_s: must be in (0, 30 days]");
  }
  if (!positive(physics_dt_s) || physics_dt_s > 0.05) {
    return invalidArgument("scenario.physics_dt_s: must be in (0, 0.05] s");
  }
  auto multiple = [&](double period) {
    const double k = period / physics_dt_s;
    return positive(period) && std::abs(k - std::round(k)) < 1e-6 && std::round(k) >= 1.0;
  };
  if (!multiple(odometry_period_s)) {
    return invalidArgument("scenario.odometry_period_s: must be a multiple of physics_dt_s");
  }
  if (!multiple(record_period_s)) {
    return invalidArgument("scenario.record_period_s: must be a multiple of physics_dt_s");
  }
  if (!multiple(acceptance_period_s)) {
    return invalidArgument("scenario.acceptance_period_s: must be a multiple of physics_dt_s");
  }
  if (snapshot_period_s != 0.0 && !multiple(snapshot_period_s)) {
    return invalidArgument("scenario.snapshot_period_s: 0 or a multiple of physics_dt_s");
  }
  if (!positive(trace_png_scale) || trace_png_scale > 8.0) {
    return invalidArgument("scenario.trace_png_scale: must be in (0, 8]");
  }
  if (!multiple(1.0 / laser.rate_hz)) {
    return invalidArgument(
        "scenario.laser.rate_hz: the scan period must be a multiple of "
        "physics_dt_s");
  }
  for (const Status& s :
       {layout.validate(), forklift.validate(), network.validate(), dynamics.validate(),
        encoders.validate(), odometry.validate(), laser.validate(), time_map.validate()}) {
    if (!s) return s;
  }
  if (robots.empty() || robots.size() > 64) {
    return invalidArgument("scenario.robots: 1 to 64 robots");
  }
  std::set<std::string> names;
  for (const RobotSpec& r : robots) {
    if (r.name.empty() || r.name.find_first_of("/\\ \t") != std::string::npos) {
      return invalidArgument("scenario.robots: name '" + r.name + "' is not a plain word");
    }
    if (!names.insert(r.name).second) {
      return invalidArgument("scenario.robots: duplicate name '" + r.name + "'");
    }
    if (!r.start.isFinite() || !std::isfinite(r.clock_offset_s)) {
      return invalidArgument("scenario.robots[" + r.name + "]: start and clock offset finite");
    }
  }
  return Status::ok();
}

core::Result<Scenario> parseScenario(const YAML::Node& root, const std::string& base_dir) {
  try {
    return parseUnchecked(root, base_dir);
  } catch (const YAML::Exception& e) {
    return invalidArgument(std::string("scenario: ") + e.what());
  }
}

Status replaceLayout(const std::string& layout_path, Scenario* scenario) {
  auto layout = loadLayoutFile(layout_path);
  if (!layout) return layout.status();
  scenario->layout = *layout;
  Status starts = resolveAutoStarts(scenario);
  if (!starts) return starts;
  return scenario->validate();
}

core::Result<Scenario> loadScenarioFile(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return core::Status(core::StatusCode::kNotFound, "cannot open scenario file " + path);
  } catch (const YAML::Exception& e) {
    return invalidArgument(path + ": " + e.what());
  }
  auto s = parseScenario(root, std::filesystem::path(path).parent_path().string());
  if (!s) return invalidArgument(path + ": " + s.status().message());
  s->source_path = path;
  return s;
}

}  // namespace deltamap::sim
