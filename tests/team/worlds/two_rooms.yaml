# The multi-process team tests' world: two 12 m x 12 m rooms with no door between them, so a
# change in room A is seen by r1 only and can reach r2 and r3 (room B) only over the network.
# Room A holds one 1.5 m container, removed by the forklift at forklift.start_s (the only
# change: the next would come after 1e5 s; a clearance of 0.1 m so that r1 wandering near it
# does not postpone it); pillars give the pose tracker structure.
scenario:
  name: two-rooms
  seed: 7
  runs: 1
  duration_s: 600
  output_dir: out/two-rooms
  layout:
    name: two-rooms
    width_m: 24
    height_m: 12
    resolution_m: 0.05
    outer_wall_thickness_m: 0.25
    initial_fill: 1.0
    walls:
      - {from: [12, 0], to: [12, 12], thickness_m: 0.3}
    rects:
      - [2.0, 8.5, 0.6, 0.6]
      - [8.5, 2.0, 0.6, 1.2]
      - [9.0, 9.0, 1.0, 0.5]
      - [15.0, 4.0, 1.0, 1.0]
      - [20.0, 8.0, 1.2, 0.6]
      - [18.0, 1.5, 0.5, 2.0]
      - [16.0, 9.5, 0.6, 0.6]
    slots:
      - [5.25, 5.25, 1.5, 1.5]
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 30
  snapshot_period_s: 0
  forklift: {period_s: 100000, start_s: 40, clearance_m: 0.1, add_probability: 0.0}
  network: {latency_s: 0.005, jitter_s: 0.002, loss_probability: 0.0}
  dynamics:
    wheel_base_m: 0.33
    motor_time_constant_s: 0.1
    max_accel_mps2: 0.6
    max_decel_mps2: 1.2
    max_wheel_speed_mps: 1.2
    robot_radius_m: 0.25
  encoders:
    ticks_per_mm: 128
    left_radius_error: 0.001
    right_radius_error: -0.001
    random_sigma_per_sqrt_m: 0.0005
    slip_events_per_m: 0.0
    slip_fraction_max: 0.1
  odometry: {wheel_base_m: 0.3315, quantize_like_sip: true}
  laser:
    beam_count: 181
    fov_deg: 180
    range_max_m: 8.183
    range_unit_m: 0.001
    noise_sigma_m: 0.01
    invalid_probability: 0.001
    rate_hz: 10
    mount_x_m: 0.16
  time_map: {forgetting_time_s: 600}
  robots:
    - {name: r1, start: [2.5, 3.0, 45], brain: delta_mapper}
    - {name: r2, start: [14.5, 2.5, 90], brain: delta_mapper}
    - {name: r3, start: [21.5, 10.0, 180], brain: delta_mapper}
