# Paper §5.2, simulation test 2 (long-term operation): same warehouse, the forklift changes a
# container every two minutes, about 9.5 hours (328 changes after the first minute), one run.
#   deltamap-sim config/test2.yaml --out /tmp/test2
scenario:
  name: paper-test2
  seed: 200
  runs: 1
  duration_s: 39420       # 60 s + 328 × 120 s
  output_dir: out/sim-test2
  layout: layouts/fig4.yaml
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 120
  snapshot_period_s: 3600
  forklift: {period_s: 120, start_s: 60, clearance_m: 1.0}
  network: {latency_s: 0.005, jitter_s: 0.002, loss_probability: 0.02}
  encoders:
    ticks_per_mm: 128
    left_radius_error: 0.001
    right_radius_error: -0.001
    random_sigma_per_sqrt_m: 0.0005
    slip_events_per_m: 0.01
    slip_fraction_max: 0.1
  odometry: {wheel_base_m: 0.3315}
  laser: {beam_count: 181, range_max_m: 8.183, noise_sigma_m: 0.01, rate_hz: 10}
  time_map: {forgetting_time_s: 600}
  # The rovers wander (obstacle avoidance) for the first 60 s, then cover (paper §4, §5):
  # time-map skeleton goals, the distributed auction, wavefront paths, the path follower.
  # config/test1-wander.yaml is test 1 with the wander throughout (the comparison baseline).
  robots:
    - {name: r1, start: [2.5, 2.5, 0], brain: delta_mapper,
       brain_options: {coverage: {enabled: true}}}
    - {name: r2, start: [17.5, 17.5, 90], brain: delta_mapper,
       brain_options: {coverage: {enabled: true}}}
    - {name: r3, start: [32.5, 32.5, 180], brain: delta_mapper,
       brain_options: {coverage: {enabled: true}}}
