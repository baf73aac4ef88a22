# Baseline for the coverage comparison (issue #14): config/test1.yaml with the rovers wandering
# (obstacle avoidance only) for the whole run instead of covering.
#   deltamap-sim config/test1-wander.yaml --duration 7200 --runs 1 --out /tmp/wander
#
# Paper §5.1, simulation test 1: n = 3 rovers in the Fig. 4 warehouse, the virtual forklift
# adds or removes one container every minute, about two hours per run, r = 10 runs averaged
# (eq. 5 in OUT/localization_error_eq5.csv, acceptance index in OUT/acceptance_mean.csv).
#   deltamap-sim config/test1.yaml --out /tmp/test1
scenario:
  name: paper-test1-wander
  seed: 100
  runs: 10
  duration_s: 8400        # 140 changes after the first minute, as in Fig. 5
  output_dir: out/sim-test1-wander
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
    - {name: r2, start: [17.5, 17.5, 90], brain: delta_mapper}
    - {name: r3, start: [32.5, 32.5, 180], brain: delta_mapper}
