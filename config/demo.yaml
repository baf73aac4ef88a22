# A short demonstration: 10 simulated minutes of the paper's Fig. 4 warehouse with three
# robots running the Δ-mapping brain (wander policy for motion) and a forklift changing a
# container every 30 s.
#   deltamap-sim config/demo.yaml --out /tmp/demo
scenario:
  name: demo
  seed: 1
  runs: 1
  duration_s: 600
  output_dir: out/sim-demo
  layout: layouts/fig4.yaml
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 30
  snapshot_period_s: 0
  forklift: {period_s: 30, start_s: 30, clearance_m: 1.0}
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
    slip_events_per_m: 0.01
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
    - {name: r1, start: [2.5, 2.5, 0], brain: delta_mapper}
    - {name: r2, start: [17.5, 17.5, 90], brain: delta_mapper}
    - {name: r3, start: [32.5, 32.5, 180], brain: delta_mapper}
