#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

#include "core/delta_mapper/delta_mapper.h"
#include "daemon/config/option_reader.h"

namespace deltamap::daemon {

// Every tunable of the mapping pipeline, visited by an OptionReader (YAML → options, with
// ranges) or an OptionPrinter (options → YAML). One list, so reading and printing never drift.
template <typename V>
void visitDeltaMapperOptions(V& v, core::DeltaMapperOptions* o) {
  v.section("grid", [&](auto& s) {
    s.value("hit_delta", &o->grid.hit_delta, 1, 1000);
    s.value("miss_delta", &o->grid.miss_delta, -1000, -1);
    s.value("clamp_min", &o->grid.clamp_min, -32000, -1);
    s.value("clamp_max", &o->grid.clamp_max, 1, 32000);
    s.value("occupied_threshold", &o->grid.occupied_threshold, 1, 32000);
    s.value("free_threshold", &o->grid.free_threshold, -32000, -1);
  });
  v.section("time_map", [&](auto& s) {
    s.value("forgetting_time_s", &o->time_map.forgetting_time_s, 1e-3, 1e9);
    s.value("initial_value", &o->time_map.initial_value, 0.0, 1.0);
    s.value("max_step_fraction", &o->time_map.max_step_fraction, 1e-6, 0.999);
    s.value("max_free_range_m", &o->time_map_insertion.max_free_range_m, 0.0, 100.0);
  });
  v.section("likelihood", [&](auto& s) {
    s.value("sigma_m", &o->likelihood.sigma_m, 1e-3, 10.0);
    s.value("max_distance_m", &o->likelihood.max_distance_m, 1e-3, 10.0);
  });
  v.section("tracker", [&](auto& s) {
    s.value("T_robot_laser", &o->tracker.T_robot_laser);
    s.value("beam_stride", &o->tracker.beam_stride, 1, 100);
    s.value("bad_quality", &o->tracker.bad_quality, 0.0, 1.0);
    s.value("lost_after_bad_scans", &o->tracker.lost_after_bad_scans, 1, 100000);
    s.value("recover_quality", &o->tracker.recover_quality, 0.0, 1.0);
    s.value("recover_after_good_scans", &o->tracker.recover_after_good_scans, 1, 100000);
    s.value("min_points", &o->tracker.min_points, 1, 401);
    s.value("consistency_abs_m", &o->tracker.consistency_abs_m, 0.0, 10.0);
    s.value("consistency_rel", &o->tracker.consistency_rel, 0.0, 1.0);
    s.value("min_consistent_fraction", &o->tracker.min_consistent_fraction, 0.0, 1.0);
    s.value("degeneracy_ratio", &o->tracker.degeneracy_ratio, 0.0, 0.99);
    s.value("occupied_space_weight", &o->tracker.matcher.occupied_space_weight, 0.0, 1e6);
    s.value("translation_weight", &o->tracker.matcher.translation_weight, 0.0, 1e6);
    s.value("rotation_weight", &o->tracker.matcher.rotation_weight, 0.0, 1e6);
    s.value("max_iterations", &o->tracker.matcher.max_iterations, 1, 1000);
  });
  v.section("change_detector", [&](auto& s) {
    s.value("abs_tolerance_m", &o->change.abs_tolerance_m, 0.0, 10.0);
    s.value("rel_tolerance", &o->change.rel_tolerance, 0.0, 1.0);
    s.value("min_run_beams", &o->change.min_run_beams, 1, 401);
    s.value("beam_stride", &o->change.beam_stride, 1, 16);
    s.value("max_compare_range_m", &o->change.max_compare_range_m, 0.1, 100.0);
    s.value("alpha", &o->change.alpha, 1e-6, 1.0);
    s.value("q_on", &o->change.q_on, 0.0, 1.0);
    s.value("q_off", &o->change.q_off, 0.0, 1.0);
    s.value("min_compared_beams", &o->change.min_compared_beams, 1, 401);
    s.value("max_incidence_rad", &o->change.max_incidence_rad, 0.01, 1.57);
    s.value("unambiguous_margin_m", &o->change.unambiguous_margin_m, 0.0, 10.0);
    s.value("removal_depth_m", &o->change.removal_depth_m, 0.0, 2.0);
    s.value("addition_clearance_m", &o->change.addition_clearance_m, 0.0, 2.0);
    s.value("max_removal_walk_m", &o->change.max_removal_walk_m, 0.0, 20.0);
    s.value("min_unambiguous_run_beams", &o->change.min_unambiguous_run_beams, 1, 401);
    s.value("strong_scans_on", &o->change.strong_scans_on, 0, 32);
    s.value("strong_window", &o->change.strong_window, 1, 32);
    s.value("persistence_cell_m", &o->change.persistence_cell_m, 0.01, 5.0);
    s.value("persistence_time_s", &o->change.persistence_time_s, 0.001, 600.0);
    s.value("persistence_min_votes", &o->change.persistence_min_votes, 0.0, 1000.0);
  });
  v.section("scan_store", [&](auto& s) {
    s.value("capacity", &o->store.capacity, 4, 100000);
    s.value("min_travel_m", &o->store.min_travel_m, 0.0, 100.0);
    s.value("min_rotation_rad", &o->store.min_rotation_rad, 0.0, 7.0);
  });
  v.section("local_delta_mapping", [&](auto& s) {
    s.value("search_radius_m", &o->local.search_radius_m, 0.0, 10.0);
    s.value("prior_margin", &o->local.prior_margin, 0.0, 10.0);
    s.value("search_angle_rad", &o->local.search_angle_rad, 0.0, 3.2);
    s.value("min_scans", &o->local.min_scans, 1, 100000);
    s.value("surface_tolerance_cells", &o->local.surface_tolerance_cells, 0, 5);
    s.value("change_support_radius_m", &o->local.change_support_radius_m, 0.0, 10.0);
    s.value("removal_support_radius_m", &o->local.removal_support_radius_m, 0.0, 10.0);
    s.value("max_changed_structure_fraction", &o->local.max_changed_structure_fraction, 0.0, 1.0);
    s.value("min_removal_depth_m", &o->local.min_removal_depth_m, 0.0, 5.0);
    s.value("min_acceptance", &o->local.aligner.min_acceptance, 0.0, 1.0);
    s.value("false_accept_probability", &o->local.aligner.false_accept_probability, 1e-12, 0.5);
    s.value("min_overlap_cells", &o->local.aligner.min_overlap_cells, 0, 1e12);
    s.value("graph_anchor_sigma_m", &o->local.graph.anchor_sigma_m, 1e-6, 100.0);
    s.value("graph_anchor_sigma_rad", &o->local.graph.anchor_sigma_rad, 1e-6, 10.0);
    s.value("graph_max_iterations", &o->local.graph.solver_max_iterations, 1, 10000);
    s.value("graph_fix_first_node", &o->local.graph.fix_first_node);
    s.value("max_pose_deviation_m", &o->local.max_pose_deviation_m, 1e-3, 100.0);
    s.value("max_pose_deviation_rad", &o->local.max_pose_deviation_rad, 1e-3, 7.0);
    s.value("merge_recency", &o->local.merge_recency);
    s.value("unflagged_removal_depth_m", &o->local.unflagged_removal_depth_m, 0.0, 5.0);
    s.value("unflagged_addition_clearance_m", &o->local.unflagged_addition_clearance_m, 0.0, 5.0);
    s.value("render_hit_offset_cells", &o->local.renderer.insertion.hit_offset_cells, 0.0, 1.0);
  });
  v.value("tile_size_cells", &o->tile_size_cells, 4, 256);
  v.value("delta_mapping_enabled", &o->delta_mapping_enabled);
  v.value("accept_peer_maps", &o->accept_peer_maps);
  v.value("max_odometry_age_s", &o->max_odometry_age_s, 1e-3, 100.0);
  v.value("lead_in_scans", &o->lead_in_scans, 0, 100);
}

// Reads a "mapping:" YAML section over the defaults; errors name the key path. Also validates.
core::Status readDeltaMapperOptions(const YAML::Node& node, const std::string& source,
                                    core::DeltaMapperOptions* options);
// The options as YAML text (--print-config).
std::string printDeltaMapperOptions(const core::DeltaMapperOptions& options);

}  // namespace deltamap::daemon
