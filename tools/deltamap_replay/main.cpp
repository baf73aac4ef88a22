// deltamap-replay: runs the Δ-mapping pipeline on a CARMEN log, or builds an initial map M0
// from it by pose-graph SLAM (--build-map).
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <yaml-cpp/yaml.h>

#include "core/slam/trajectory_evaluation.h"
#include "daemon/config/delta_mapper_config.h"
#include "hal/files/map_png.h"
#include "hal/files/ros_map.h"
#include "tools/deltamap_replay/map_builder_config.h"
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

Status loadBuilderOptions(const std::string& path,
                          deltamap::core::PoseGraphMapBuilderOptions* options) {
  if (path.empty()) return Status::ok();
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    return deltamap::core::invalidArgument(path + ": " + e.what());
  }
  return deltamap::tools::readPoseGraphMapBuilderOptions(root["map_builder"], path, options);
}

struct BuildMapRequest {
  std::string out_dir;
  double resolution_m = 0.05;
  std::string builder_config;
  std::string relations_path;
  bool search_log = false;
  bool no_loops = false;
};

const char* outcomeName(deltamap::core::LoopSearchRecord::Outcome o) {
  using O = deltamap::core::LoopSearchRecord::Outcome;
  switch (o) {
    case O::kNoMatch:
      return "no_match";
    case O::kBorder:
      return "border";
    case O::kChance:
      return "chance";
    case O::kRunnerUp:
      return "runner_up";
    case O::kIcp:
      return "icp";
    case O::kAmbiguous:
      return "ambiguous";
    case O::kPending:
      return "verified";
  }
  return "?";
}

// --build-map: M0 from the whole log by core's PoseGraphMapBuilder, scored against the log's
// corrected poses; writes map.yaml/pgm, map.png, trajectory.txt and build_summary.yaml.
int runBuildMap(const deltamap::tools::ReplayLog& log,
                const std::vector<deltamap::core::Pose2>& odometry,
                const std::vector<deltamap::core::Pose2>& reference,
                const std::vector<double>& stamps, const BuildMapRequest& request) {
  using namespace deltamap;
  tools::BuildMapOptions options;
  options.resolution_m = request.resolution_m;
  options.T_robot_laser = tools::logLaserMount(log);
  if (auto s = loadBuilderOptions(request.builder_config, &options.builder); !s.isOk()) {
    return fail(s.message());
  }
  if (request.no_loops) {
    options.builder.loop_max_submaps_per_query = 0;
    options.builder.final_passes = 0;
  }
  options.builder.keep_search_log = request.search_log;
  const auto t0 = std::chrono::steady_clock::now();
  auto built = tools::buildMap(log, odometry, options);
  if (!built.isOk()) return fail(built.status().message());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<core::Pose2> node_reference;
  std::vector<double> node_stamps;
  for (int i : built->node_records) {
    node_reference.push_back(reference[static_cast<std::size_t>(i)]);
    node_stamps.push_back(stamps[static_cast<std::size_t>(i)]);
  }
  const auto before = core::trajectoryError(built->odometry_poses, node_reference);
  const auto after = core::trajectoryError(built->node_poses, node_reference);
  // Relations: Kümmerle-style pairs from the log's own corrected poses (every node with each
  // later node whose view overlaps: within 3 m and 1 rad), and a benchmark file if given.
  const auto pairs = core::relationsFromReference(node_reference, 3.0, 1.0, 1, 1);
  const auto rel_before = core::relationError(built->odometry_poses, pairs);
  const auto rel_after = core::relationError(built->node_poses, pairs);
  core::RelationError bench_before, bench_after;
  int bench_unmatched = 0;
  if (!request.relations_path.empty()) {
    auto relations = tools::loadRelations(request.relations_path);
    if (!relations.isOk()) return fail(relations.status().message());
    std::vector<double> sorted = node_stamps;
    if (!std::is_sorted(sorted.begin(), sorted.end())) {
      return fail("--relations: the log's timestamps are not ascending");
    }
    const auto at = tools::relationsAtStamps(*relations, node_stamps, 0.05, &bench_unmatched);
    bench_before = core::relationError(built->odometry_poses, at);
    bench_after = core::relationError(built->node_poses, at);
  }
  // Accepted closures checked against the corrected poses: a wrong closure is worse than none.
  int wrong_closures = 0, loose_closures = 0;
  double worst_closure_m = 0.0, largest_correction_m = 0.0, largest_window_m = 0.0;
  for (const auto& c : built->loop_closures) {
    const core::Pose2 truth = node_reference[static_cast<std::size_t>(c.from_node)].between(
        node_reference[static_cast<std::size_t>(c.to_node)]);
    const core::Pose2 e = truth.between(c.T_from_to);
    const double d = std::hypot(e.x_m, e.y_m);
    worst_closure_m = std::max(worst_closure_m, d);
    if (c.correction_m > largest_correction_m) {
      largest_correction_m = c.correction_m;
      largest_window_m = c.window_m;
    }
    if (!c.wrongBy(e, 0.5, 0.1, 16.3)) {
      if (d > 0.5 || std::abs(e.theta_rad) > 0.1) ++loose_closures;
    } else {
      ++wrong_closures;
      std::printf(
          "  wrong closure: node %d -> %d, %.3f m / %.3f rad off; score %.3f, runner-up "
          "%.3f, significance %.1f, window ±%.2f m\n",
          c.from_node, c.to_node, d, e.theta_rad, c.score, c.runner_up_score, c.significance,
          c.window_m);
    }
  }
  const std::string& out_dir = request.out_dir;
  const std::string yaml = out_dir + "/map.yaml";
  if (auto s = hal::saveRosMap(yaml, built->map); !s.isOk()) return fail(s.message());
  if (auto s = hal::saveMapPng(out_dir + "/map.png", built->map); !s.isOk()) {
    return fail(s.message());
  }
  if (auto s = tools::writeTrajectory(out_dir + "/trajectory.txt", node_stamps, built->node_poses);
      !s.isOk()) {
    return fail(s.message());
  }
  const auto& d = built->diagnostics;
  std::printf("built M0: %d graph nodes, %d scan-match edges, %.1f s; map %dx%d at %.3f m\n",
              static_cast<int>(built->node_records.size()), built->icp_edges, seconds,
              built->map.geometry.width(), built->map.geometry.height(), request.resolution_m);
  std::printf(
      "sequential matches: %d edges of %d attempts, %d nodes unmatched, %d correlative "
      "starts\n",
      d.sequential_edges, d.sequential_attempts, d.sequential_unmatched, d.correlative_starts);
  std::printf(
      "loop closures: %d searches from %d queries; %d proposed, rejected %d on the border, %d "
      "by chance, %d by the runner-up, %d by ICP; %d verified, rejected %d ambiguous, %d "
      "unconfirmed, %d by residual; %d accepted in %d groups (%d groups taken out)\n",
      d.loop_searches, d.loop_queries, d.loop_proposed, d.loop_rejected_border,
      d.loop_rejected_chance, d.loop_rejected_runner_up, d.loop_rejected_icp, d.loop_verified,
      d.loop_rejected_ambiguous, d.loop_rejected_unconfirmed, d.loop_rejected_residual,
      d.loop_accepted, d.groups_accepted, d.groups_rejected);
  std::printf(
      "accepted closures against the corrected poses: %d wrong (> 0.5 m or 0.1 rad and beyond "
      "their covariance, chi2 > 16.3), %d off only along what they leave open; worst %.3f m; "
      "largest correction %.2f m (found in a ±%.2f m window)\n",
      wrong_closures, loose_closures, worst_closure_m, largest_correction_m, largest_window_m);
  std::printf(
      "error vs the log's corrected poses (%d nodes):\n"
      "  odometry  RMS %.3f m (gauge-free %.3f), mean %.3f, max %.3f; relations %.3f m / %.4f "
      "rad\n"
      "  built     RMS %.3f m (gauge-free %.3f), mean %.3f, max %.3f; relations %.3f m / %.4f "
      "rad\n",
      after.count, before.rms_position_m, before.aligned_rms_position_m, before.mean_position_m,
      before.max_position_m, rel_before.mean_translation_m, rel_before.mean_rotation_rad,
      after.rms_position_m, after.aligned_rms_position_m, after.mean_position_m,
      after.max_position_m, rel_after.mean_translation_m, rel_after.mean_rotation_rad);
  std::printf("  (relations: %d node pairs within 3 m and 1 rad of each other in the log)\n",
              rel_after.count);
  if (!request.relations_path.empty()) {
    std::printf(
        "benchmark relations (%d used, %d without a node): odometry %.3f m / %.4f rad, "
        "built %.3f m / %.4f rad\n",
        bench_after.count, bench_unmatched, bench_before.mean_translation_m,
        bench_before.mean_rotation_rad, bench_after.mean_translation_m,
        bench_after.mean_rotation_rad);
  }
  {
    std::ofstream summary(out_dir + "/build_summary.yaml");
    summary.precision(6);
    summary << "nodes: " << after.count << "\nseconds: " << seconds
            << "\nodometry_rms_m: " << before.rms_position_m
            << "\nodometry_aligned_rms_m: " << before.aligned_rms_position_m
            << "\nrms_m: " << after.rms_position_m
            << "\naligned_rms_m: " << after.aligned_rms_position_m
            << "\nmean_m: " << after.mean_position_m << "\nmax_m: " << after.max_position_m
            << "\nrelations: " << rel_after.count
            << "\nrelation_translation_m: " << rel_after.mean_translation_m
            << "\nrelation_rotation_rad: " << rel_after.mean_rotation_rad
            << "\nodometry_relation_translation_m: " << rel_before.mean_translation_m
            << "\nloop_searches: " << d.loop_searches << "\nloop_proposed: " << d.loop_proposed
            << "\nloop_verified: " << d.loop_verified << "\nloop_accepted: " << d.loop_accepted
            << "\nloop_rejected: "
            << d.loop_rejected_border + d.loop_rejected_chance + d.loop_rejected_runner_up +
                   d.loop_rejected_icp + d.loop_rejected_ambiguous + d.loop_rejected_unconfirmed +
                   d.loop_rejected_residual
            << "\nwrong_closures: " << wrong_closures << "\nworst_closure_m: " << worst_closure_m
            << "\ngroups_accepted: " << d.groups_accepted
            << "\ngroups_rejected: " << d.groups_rejected << "\n";
    if (!request.relations_path.empty()) {
      summary << "benchmark_relations: " << bench_after.count
              << "\nbenchmark_translation_m: " << bench_after.mean_translation_m
              << "\nbenchmark_rotation_rad: " << bench_after.mean_rotation_rad << "\n";
    }
  }
  if (request.search_log) {
    std::ofstream csv(out_dir + "/loop_searches.csv");
    csv << "query,anchor,final_pass,window_m,window_rad,score,runner_up,significance,"
           "correction_m,outcome\n";
    for (const auto& r : d.searches) {
      csv << r.query << ',' << r.anchor << ',' << (r.final_pass ? 1 : 0) << ',' << r.window_m << ','
          << r.window_rad << ',' << r.score << ',' << r.runner_up_score << ',' << r.significance
          << ',' << r.correction_m << ',' << outcomeName(r.outcome) << '\n';
    }
  }
  std::printf("wrote %s, %s/map.png, %s/trajectory.txt, %s/build_summary.yaml\n", yaml.c_str(),
              out_dir.c_str(), out_dir.c_str(), out_dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{"Runs deltamap's Δ-mapping pipeline on a CARMEN log (FLASER / ROBOTLASER1 / ODOM)"};
  std::string log_path, map_path, out_dir = "replay-out", config_path;
  bool build_map = false;
  double odometry_noise = 0.0, rotation_noise = 0.0, resolution = 0.05, range_max = 50.0;
  std::uint64_t seed = 1;
  int max_scans = 0;
  bool corrupt = false, no_loops = false, print_builder_config = false, search_log = false;
  std::string builder_config, relations_path;
  core::OdometryCorruptionOptions corruption;
  app.add_option("log", log_path, "CARMEN log (plain or .gz)")->required();
  app.add_flag("--build-map", build_map,
               "build an initial map M0 from the whole log by pose-graph SLAM (core/slam)");
  app.add_option("--map", map_path, "initial map M0 (ROS map YAML) to run the pipeline against");
  app.add_option("--out", out_dir, "output folder")->capture_default_str();
  app.add_option("--config", config_path, "YAML file with a 'mapping:' section (deltamapd format)");
  app.add_option("--odometry-noise", odometry_noise,
                 "perturb the log's (corrected) poses: translation noise fraction per step")
      ->capture_default_str();
  app.add_option("--rotation-noise", rotation_noise, "rotation noise, rad per sqrt(m)")
      ->capture_default_str();
  app.add_flag("--corrupt", corrupt,
               "corrupt the log's (corrected) poses per step with the issue #11 model: scale, "
               "lateral and rotation noise (see --corrupt-*); replaces --odometry-noise");
  app.add_option("--corrupt-scale", corruption.scale_sigma, "σ of the per-step scale error")
      ->capture_default_str();
  app.add_option("--corrupt-lateral", corruption.lateral_sigma,
                 "σ of the per-step sideways error, fraction of the step length")
      ->capture_default_str();
  app.add_option("--corrupt-rotation", corruption.rotation_sigma,
                 "σ of the per-step rotation error, fraction of the step's turn")
      ->capture_default_str();
  app.add_option("--corrupt-rotation-per-m", corruption.rotation_per_m_sigma,
                 "σ of the per-step rotation error, rad per metre travelled")
      ->capture_default_str();
  app.add_option("--corrupt-rotation-bias-per-m", corruption.rotation_bias_per_m,
                 "systematic heading drift, rad per metre travelled")
      ->capture_default_str();
  app.add_option("--seed", seed, "seed of the perturbation")->capture_default_str();
  app.add_option("--resolution", resolution, "cell size of a built map, m")->capture_default_str();
  app.add_option("--range-max", range_max, "readings at or beyond this have no return, m")
      ->capture_default_str();
  app.add_option("--max-scans", max_scans, "stop after this many laser records (0: all)");
  app.add_option("--builder-config", builder_config,
                 "YAML file with a 'map_builder:' section (core/slam PoseGraphMapBuilder)");
  app.add_flag("--print-builder-config", print_builder_config,
               "print the map builder's options (with --builder-config applied) and exit");
  app.add_option("--relations", relations_path,
                 "benchmark relations (Freiburg format, FIXED t1 t2 x y z roll pitch yaw) to "
                 "score the built trajectory on");
  app.add_flag("--search-log", search_log, "write every loop-closure search to loop_searches.csv");
  app.add_flag("--no-loops", no_loops, "build without loop closures (sequential matches only)");
  CLI11_PARSE(app, argc, argv);

  if (print_builder_config) {
    core::PoseGraphMapBuilderOptions options;
    if (auto s = loadBuilderOptions(builder_config, &options); !s.isOk()) return fail(s.message());
    std::fputs(tools::printPoseGraphMapBuilderOptions(options).c_str(), stdout);
    return 0;
  }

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

  std::vector<core::Pose2> reference;
  std::vector<double> stamps;
  for (const auto& r : log->lasers) {
    reference.push_back(r.robot_pose);
    stamps.push_back(r.timestamp_s);
  }
  if (auto s = corruption.validate(); !s.isOk()) return fail(s.message());
  const std::vector<core::Pose2> odometry =
      corrupt ? core::corruptOdometry(reference, corruption, seed)
              : tools::replayOdometry(*log, odometry_noise, rotation_noise, seed);

  if (build_map) {
    BuildMapRequest request;
    request.out_dir = out_dir;
    request.resolution_m = resolution;
    request.builder_config = builder_config;
    request.relations_path = relations_path;
    request.search_log = search_log;
    request.no_loops = no_loops;
    return runBuildMap(*log, odometry, reference, stamps, request);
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
