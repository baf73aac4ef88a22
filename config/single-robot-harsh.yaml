# One robot, 2 simulated hours, the fork-lift body every 60 s, twice the p3dx odometry errors with slips of 0.5-2 s, and a laser with sigma 15 mm, 0.5 % dropouts, more mixed pixels and short returns
# (profiles: simulator/sensors/profiles.h, docs/simulator.md). The layout is the tuning set's
# gen-t1 (config/matrix/README.md); another layout of the family or Fig. 4:
#   deltamap-sim config/single-robot-harsh.yaml --layout config/layouts/gen-e1.yaml --out OUT
#   deltamap-sim config/single-robot-harsh.yaml --layout config/layouts/fig4.yaml --out OUT
# The fork-lift is a body for generated layouts (a vehicle driving from its dock, seen by the
# laser, in no map); Fig. 4 names no dock and keeps the paper's teleporting fork-lift unless
# forklift.mode says body.
scenario:
  name: single-robot-harsh
  seed: 100
  runs: 1
  duration_s: 7200
  output_dir: out/sim-single-harsh
  layout: layouts/gen-t1.yaml
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 60
  snapshot_period_s: 1800
  forklift: {period_s: 60, start_s: 60, clearance_m: 1.0, mode: auto}
  network: {latency_s: 0.005, jitter_s: 0.002, loss_probability: 0.02}
  encoders: {profile: harsh}
  laser: {profile: harsh, beam_count: 181, range_max_m: 8.183, rate_hz: 10}
  time_map: {forgetting_time_s: 600}
  robots:
    - {name: r1, start: auto, brain: delta_mapper}
