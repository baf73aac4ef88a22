# Issue #5 end-to-end check, one robot: the Fig. 4 warehouse, the forklift every 60 s for two
# simulated hours. OUT/run-*/summary.yaml reports the changes the robot's laser saw, how many
# were in its map correctly within 60 s (changes_mapped.csv; ..._laser_observed judges the
# cells the laser's true rays saw instead of those its time-map says), the map cells it changed
# where the world never changed (false_changes; cells of a refilled slot that the map still shows empty are
# stale_cells), and its localization error (eq. 4). audit_r1.csv lists every local Δ-mapping job
# and what its merge made right and wrong against the ground truth.
# single-robot-static.yaml is the same run without map updating.
#   deltamap-sim config/single-robot.yaml --out /tmp/single
scenario:
  name: single-robot
  seed: 100
  runs: 1
  duration_s: 7200
  output_dir: out/sim-single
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
  robots:
    - {name: r1, start: [2.5, 2.5, 0], brain: delta_mapper}
