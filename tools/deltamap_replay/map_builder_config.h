#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

#include "core/slam/pose_graph_map_builder.h"
#include "daemon/config/option_reader.h"

namespace deltamap::tools {

// Every tunable of core's PoseGraphMapBuilder, visited by daemon's OptionReader (YAML →
// options, with ranges) or OptionPrinter (options → YAML): one list for reading and printing.
template <typename V>
void visitMatcherOptions(V& v, core::BranchAndBoundMatcherOptions* o) {
  v.value("resolution_m", &o->resolution_m, 1e-3, 1.0);
  v.value("kernel_sigma_m", &o->kernel_sigma_m, 1e-3, 5.0);
  v.value("levels", &o->levels, 1, 12);
  v.value("max_grid_size_m", &o->max_grid_size_m, 1.0, 1000.0);
  v.value("min_angle_step_rad", &o->min_angle_step_rad, 1e-5, 0.2);
  v.value("exclusion_m", &o->exclusion_m, 0.0, 100.0);
  v.value("exclusion_rad", &o->exclusion_rad, 0.0, 3.2);
  v.value("runner_up_floor", &o->runner_up_floor, 1e-3, 1.0);
  v.value("chance_samples", &o->chance_samples, 0, 100000);
  v.value("chance_min_m", &o->chance_min_m, 0.0, 100.0);
  v.value("chance_min_rad", &o->chance_min_rad, 0.0, 3.2);
}

template <typename V>
void visitPoseGraphMapBuilderOptions(V& v, core::PoseGraphMapBuilderOptions* o) {
  v.value("T_robot_laser", &o->T_robot_laser);
  v.value("max_nodes", &o->max_nodes, 2, 200000);
  v.value("min_travel_m", &o->min_travel_m, 0.0, 100.0);
  v.value("min_rotation_rad", &o->min_rotation_rad, 0.0, 7.0);
  v.value("max_match_range_m", &o->max_match_range_m, 0.1, 1000.0);
  v.section("odometry", [&](auto& s) {
    s.value("translation_fraction", &o->odometry_translation_fraction, 0.0, 10.0);
    s.value("translation_min_m", &o->odometry_translation_min_m, 1e-6, 10.0);
    s.value("rotation_fraction", &o->odometry_rotation_fraction, 0.0, 10.0);
    s.value("rotation_per_m", &o->odometry_rotation_per_m, 0.0, 10.0);
    s.value("rotation_min_rad", &o->odometry_rotation_min_rad, 1e-6, 10.0);
  });
  v.section("sequential", [&](auto& s) {
    s.value("neighbours", &o->sequential_neighbours, 1, 20);
    s.value("gate_sigmas", &o->sequential_gate_sigmas, 1e-3, 100.0);
    s.value("local_map_nodes", &o->local_map_nodes, 1, 100);
    s.value("information_scale", &o->sequential_information_scale, 1e-9, 1e9);
    s.value("huber_delta", &o->huber_delta, 1e-6, 1e6);
    s.section("local_matcher", [&](auto& m) { visitMatcherOptions(m, &o->local_matcher); });
  });
  v.section("icp", [&](auto& s) {
    s.value("max_iterations", &o->icp.max_iterations, 1, 1000);
    s.value("initial_correspondence_distance_m", &o->icp.initial_correspondence_distance_m, 1e-3,
            10.0);
    s.value("final_correspondence_distance_m", &o->icp.final_correspondence_distance_m, 1e-3, 10.0);
    s.value("point_stride", &o->icp.point_stride, 1, 100);
    s.value("query_stride", &o->icp.query_stride, 1, 100);
    s.value("normal_neighbour_distance_m", &o->icp.normal_neighbour_distance_m, 1e-3, 10.0);
    s.value("min_overlap", &o->icp.min_overlap, 0.0, 1.0);
    s.value("max_rms_m", &o->icp.max_rms_m, 1e-4, 10.0);
    s.value("min_correspondences", &o->icp.min_correspondences, 1, 100000);
    s.value("robust_scale_m", &o->icp.robust_scale_m, 1e-4, 10.0);
    s.value("residual_sigma_m", &o->icp.residual_sigma_m, 1e-4, 10.0);
    s.value("information_scale", &o->icp.information_scale, 1e-9, 1e9);
  });
  v.section("drift", [&](auto& s) {
    s.value("translation_fraction", &o->drift_translation_fraction, 0.0, 10.0);
    s.value("translation_min_m", &o->drift_translation_min_m, 1e-6, 10.0);
    s.value("rotation_fraction", &o->drift_rotation_fraction, 0.0, 10.0);
    s.value("rotation_per_m", &o->drift_rotation_per_m, 0.0, 10.0);
    s.value("rotation_min_rad", &o->drift_rotation_min_rad, 1e-6, 10.0);
  });
  v.section("loop", [&](auto& s) {
    s.value("submap_spacing_m", &o->submap_spacing_m, 1e-3, 1000.0);
    s.value("submap_half_path_m", &o->submap_half_path_m, 1e-3, 1000.0);
    s.value("min_path_m", &o->loop_min_path_m, 0.0, 1e6);
    s.value("max_distance_m", &o->loop_max_distance_m, 0.0, 1000.0);
    s.value("window_sigmas", &o->window_sigmas, 1e-3, 100.0);
    s.value("window_min_m", &o->window_min_m, 0.0, 100.0);
    s.value("window_min_rad", &o->window_min_rad, 0.0, 3.2);
    s.value("window_max_m", &o->window_max_m, 0.0, 100.0);
    s.value("window_max_rad", &o->window_max_rad, 0.0, 3.2);
    s.value("max_submaps_per_query", &o->loop_max_submaps_per_query, 0, 50);
    s.value("query_spacing_m", &o->loop_query_spacing_m, 1e-3, 1000.0);
    s.value("query_max_points", &o->query_max_points, 10, 100000);
    s.value("min_score", &o->loop_min_score, 0.0, 0.999);
    s.value("min_significance", &o->loop_min_significance, 0.0, 1e6);
    s.value("max_runner_up_ratio", &o->loop_max_runner_up_ratio, 1e-3, 1.0);
    s.value("max_icp_shift_m", &o->loop_max_icp_shift_m, 1e-4, 100.0);
    s.value("max_icp_shift_rad", &o->loop_max_icp_shift_rad, 1e-4, 3.2);
    s.value("group_size", &o->loop_group_size, 1, 100);
    s.value("group_path_m", &o->loop_group_path_m, 1e-3, 1e6);
    s.value("group_tolerance_m", &o->loop_group_tolerance_m, 1e-4, 100.0);
    s.value("group_tolerance_rad", &o->loop_group_tolerance_rad, 1e-4, 3.2);
    s.value("max_residual_m", &o->loop_max_residual_m, 1e-4, 100.0);
    s.value("max_residual_rad", &o->loop_max_residual_rad, 1e-4, 3.2);
    s.value("max_residual_chi2", &o->loop_max_residual_chi2, 1e-3, 1e9);
    s.value("information_scale", &o->loop_information_scale, 1e-9, 1e9);
    s.value("cauchy_scale", &o->loop_cauchy_scale, 1e-6, 1e6);
    s.value("final_passes", &o->final_passes, 0, 10);
    s.section("matcher", [&](auto& m) { visitMatcherOptions(m, &o->loop_matcher); });
  });
  v.value("solver_max_iterations", &o->solver_max_iterations, 1, 10000);
}

// Reads a "map_builder:" YAML section over the defaults; errors name the key path. Also
// validates.
core::Status readPoseGraphMapBuilderOptions(const YAML::Node& node, const std::string& source,
                                            core::PoseGraphMapBuilderOptions* options);
// The options as YAML text.
std::string printPoseGraphMapBuilderOptions(const core::PoseGraphMapBuilderOptions& options);

}  // namespace deltamap::tools
