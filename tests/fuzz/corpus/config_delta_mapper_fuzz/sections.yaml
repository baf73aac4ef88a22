grid: {hit_delta: 20, miss_delta: -5, clamp_min: -100, clamp_max: 100}
time_map: {forgetting_time_s: 600, initial_value: 0.5}
tracker:
  T_robot_laser: [0.1, 0.0, 0.0]
  beam_stride: 3
  min_points: 40
change_detector: {abs_tolerance_m: 0.1, q_on: 0.8, q_off: 0.2}
local_delta_mapping: {search_radius_m: 2.0, graph_fix_first_node: true, min_overlap_cells: 100}
tile_size_cells: 32
delta_mapping_enabled: true
max_odometry_age_s: 0.5
