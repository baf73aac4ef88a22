# Paper §5.3, simulation test 3 (roles): robot 1 performs Δ-mapping and sends its map
# variations, robot 2 only receives and merges them, robot 3 does neither. One run; the
# paper's Fig. 7 shows robot 3 losing localization after ~3800 s and robot 2 after ~4720 s.
# Every robot runs the delta_mapper brain (core::DeltaMapper); the roles are passed
# to it through BrainContext (delta_mapping_enabled, accept_peer_maps, sending tiles).
#   deltamap-sim config/test3.yaml --out /tmp/test3
scenario:
  name: paper-test3
  seed: 300
  runs: 1
  duration_s: 7200
  output_dir: out/sim-test3
  layout: layouts/fig4.yaml
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 60
  snapshot_period_s: 1800
  forklift: {period_s: 60, start_s: 60, clearance_m: 1.0}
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
  # The rovers wander for the first 60 s, then cover (paper §4): time-map skeleton goals, the
  # distributed auction, wavefront paths; a lost robot falls back to the wander.
  robots:
    - name: r1
      start: [2.5, 2.5, 0]
      brain: delta_mapper
      brain_options: {coverage: {enabled: true}}
      role: {delta_mapping: true, send_maps: true, receive_maps: true}
    - name: r2
      start: [17.5, 17.5, 90]
      brain: delta_mapper
      brain_options: {coverage: {enabled: true}}
      role: {delta_mapping: false, send_maps: false, receive_maps: true}
    - name: r3
      start: [32.5, 32.5, 180]
      brain: delta_mapper
      brain_options: {coverage: {enabled: true}}
      role: {delta_mapping: false, send_maps: false, receive_maps: false}
