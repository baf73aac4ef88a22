// deltamap-replay: runs the Δ-mapping pipeline on a CARMEN log, or builds an initial map M0
// from it by pose-graph SLAM (--build-map).
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <yaml-cpp/yaml.h>

#include "daemon/config/delta_mapper_config.h"
#include "hal/files/map_png.h"
#include "hal/files/ros_map.h"
#include "tools/deltamap_replay/replay.h"

namespace {

using deltamap::core::Status;
namespace fs = std::filesystem;

int fail(const std::string& message) {
  std::fprintf(stderr, "deltamap-replay: %s\n", message.c_str());
  return 1;
}

// Progress line with an ETA on stderr, at most a few times a second.
class Progress {
 public:
  void operator()(std::size_t done, std::size_t total) {
    const auto now = std::chrono::steady_clock::now();
    if (done != total && now - last_ < std::chrono::milliseconds(250)) return;
    last_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double eta = done == 0 ? 0.0 : elapsed * (double(total) / double(done) - 1.0);
    std::fprintf(stderr, "\r  scans %zu/%zu (%3.0f%%)  elapsed %5.1f s  eta %5.1f s", done, total,
                 100.0 * double(done) / double(total ? total : 1), elapsed, eta);
    if (done == total) std::fprintf(stderr, "\n");
  }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{"Runs deltamap's Δ-mapping pipeline on a CARMEN log (FLASER / ROBOTLASER1 / ODOM)"};
  std::string log_path, map_path, out_dir = "replay-out", config_path;
  bool build_map = false;
  double odometry_noise = 0.0, rotation_noise = 0.0, resolution = 0.05, range_max = 50.0;
  std::uint64_t seed = 1;
  int max_scans = 0;
  app.add_option("log", log_path, "CARMEN log (plain or .gz)")->required();
  app.add_flag("--build-map", build_map,
               "build an initial map M0 from the whole log with the scan graph aligner");
  app.add_option("--map", map_path, "initial map M0 (ROS map YAML) to run the pipeline against");
  app.add_option("--out", out_dir, "output folder")->capture_default_str();
  app.add_option("--config", config_path, "YAML file with a 'mapping:' section (deltamapd format)");
  app.add_option("--odometry-noise", odometry_noise,
                 "perturb the log's (corrected) poses: translation noise fraction per step")
      ->capture_default_str();
  app.add_option("--rotation-noise", rotation_noise, "rotation noise, rad per sqrt(m)")
      ->capture_default_str();
  app.add_option("--seed", seed, "seed of the perturbation")->capture_default_str();
  app.add_option("--resolution", resolution, "cell size of a built map, m")->capture_default_str();
  app.add_option("--range-max", range_max, "readings at or beyond this have no return, m")
      ->capture_default_str();
  app.add_option("--max-scans", max_scans, "stop after this many laser records (0: all)");
  CLI11_PARSE(app, argc, argv);

  if (!build_map && map_path.empty()) {
    return fail("give --map M0.yaml to run the pipeline, or --build-map to make M0 from the log");
  }
  hal::CarmenOptions carmen;
  carmen.range_max_m = range_max;
  auto log = tools::loadReplayLog(log_path, carmen, max_scans);
  if (!log.isOk()) return fail(log.status().message());
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return fail(out_dir + ": " + ec.message());
  std::printf("log: %zu laser records, %lld odometry records, %lld timestamps clamped\n",
              log->lasers.size(), static_cast<long long>(log->odometry_records),
              static_cast<long long>(log->clamped_timestamps));

  const std::vector<core::Pose2> odometry =
      tools::replayOdometry(*log, odometry_noise, rotation_noise, seed);
  std::vector<core::Pose2> reference;
  std::vector<double> stamps;
  for (const auto& r : log->lasers) {
    reference.push_back(r.robot_pose);
    stamps.push_back(r.timestamp_s);
  }

  if (build_map) {
    tools::BuildMapOptions options;
    options.resolution_m = resolution;
    options.T_robot_laser = tools::logLaserMount(*log);
    const auto t0 = std::chrono::steady_clock::now();
    auto built = tools::buildMap(*log, odometry, options);
    if (!built.isOk()) return fail(built.status().message());
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::vector<core::Pose2> node_reference;
    std::vector<double> node_stamps;
    for (int i : built->node_records) {
      node_reference.push_back(reference[static_cast<std::size_t>(i)]);
      node_stamps.push_back(stamps[static_cast<std::size_t>(i)]);
    }
    const auto before = tools::trajectoryError(built->odometry_poses, node_reference);
    const auto after = tools::trajectoryError(built->node_poses, node_reference);
    const std::string yaml = out_dir + "/map.yaml";
    if (auto s = hal::saveRosMap(yaml, built->map); !s.isOk()) return fail(s.message());
    if (auto s = hal::saveMapPng(out_dir + "/map.png", built->map); !s.isOk()) {
      return fail(s.message());
    }
    if (auto s =
            tools::writeTrajectory(out_dir + "/trajectory.txt", node_stamps, built->node_poses);
        !s.isOk()) {
      return fail(s.message());
    }
    std::printf("built M0: %d graph nodes, %d scan-match edges, %.1f s; map %dx%d at %.3f m\n",
                static_cast<int>(built->node_records.size()), built->icp_edges, seconds,
                built->map.geometry.width(), built->map.geometry.height(), resolution);
    std::printf(
        "error vs the log's corrected poses: odometry mean %.3f m (max %.3f), relative "
        "%.4f m / %.4f rad per step\n",
        before.mean_position_m, before.max_position_m, before.mean_relative_translation_m,
        before.mean_relative_rotation_rad);
    std::printf(
        "                                    aligned  mean %.3f m (max %.3f), relative "
        "%.4f m / %.4f rad per step\n",
        after.mean_position_m, after.max_position_m, after.mean_relative_translation_m,
        after.mean_relative_rotation_rad);
    std::printf("wrote %s, %s/map.png, %s/trajectory.txt\n", yaml.c_str(), out_dir.c_str(),
                out_dir.c_str());
    return 0;
  }

  auto m0 = hal::loadRosMap(map_path);
  if (!m0.isOk()) return fail(m0.status().message());
  core::DeltaMapperOptions options;
  if (!config_path.empty()) {
    YAML::Node root;
    try {
      root = YAML::LoadFile(config_path);
    } catch (const YAML::Exception& e) {
      return fail(config_path + ": " + e.what());
    }
    if (auto s = daemon::readDeltaMapperOptions(root["mapping"], config_path, &options);
        !s.isOk()) {
      return fail(s.message());
    }
  }
  if (config_path.empty()) options.tracker.T_robot_laser = tools::logLaserMount(*log);
  core::OccupancyGrid grid(m0->geometry, options.grid);
  if (auto s = grid.fromProbability(*m0); !s.isOk()) return fail(s.message());
  Progress progress;
  auto run = tools::runPipeline(*log, odometry, grid, options, std::ref(progress));
  if (!run.isOk()) return fail(run.status().message());
  std::vector<double> run_stamps;
  for (auto t : run->stamps_us) run_stamps.push_back(core::usToSeconds(t));
  if (auto s = tools::writeTrajectory(out_dir + "/trajectory.txt", run_stamps, run->estimates);
      !s.isOk()) {
    return fail(s.message());
  }
  core::ProbabilityGrid final_map;
  run->mapper->map().toProbability(&final_map);
  if (auto s = hal::saveRosMap(out_dir + "/map.yaml", final_map); !s.isOk()) {
    return fail(s.message());
  }
  if (auto s = hal::saveMapPng(out_dir + "/map.png", final_map); !s.isOk())
    return fail(s.message());
  if (auto s = hal::saveTimeMapPng(out_dir + "/time_map.png", run->mapper->timeMap()); !s.isOk()) {
    return fail(s.message());
  }
  const auto& c = run->counters;
  std::vector<core::Pose2> run_reference;
  std::size_t k = 0;
  for (std::size_t i = 0; i < log->lasers.size() && k < run->stamps_us.size(); ++i) {
    if (log->lasers[i].scan.stamp_us == run->stamps_us[k]) {
      run_reference.push_back(reference[i]);
      ++k;
    }
  }
  const auto err = tools::trajectoryError(run->estimates, run_reference);
  std::printf(
      "scans %llu (rejected %llu, without odometry %llu, lost %lld); stored %llu; "
      "local Δ-mappings %llu: %llu merged, %llu refused\n",
      (unsigned long long)c.scans, (unsigned long long)c.scans_rejected,
      (unsigned long long)c.scans_without_odometry, (long long)run->lost_scans,
      (unsigned long long)c.stored_scans, (unsigned long long)c.jobs_started,
      (unsigned long long)c.merges_accepted, (unsigned long long)c.merges_refused);
  for (const auto& reason : run->job_reasons) std::printf("  local Δ-mapping %s\n", reason.c_str());
  std::printf("pose error vs the log's corrected poses: mean %.3f m, max %.3f m\n",
              err.mean_position_m, err.max_position_m);
  std::printf("wrote %s/{trajectory.txt,map.yaml,map.png,time_map.png}\n", out_dir.c_str());
  return 0;
}
