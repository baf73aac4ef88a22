# One robot, 2 simulated hours, the fork-lift body every 60 s, a Pioneer 3-DX's odometry (wheel radii 0.3-0.4 % off, wheel base 1 %, 5 mm/sqrt(m), slips of lost traction lasting 0.2-1 s) and an LMS200 with its datasheet errors, dropouts, mixed pixels and spurious short returns
# (profiles: simulator/sensors/profiles.h, docs/simulator.md). The layout is the tuning set's
# gen-t1 (config/matrix/README.md); another layout of the family or Fig. 4:
#   deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-e1.yaml --out OUT
#   deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/fig4.yaml --out OUT
# The fork-lift is a body for generated layouts (a vehicle driving from its dock, seen by the
# laser, in no map); Fig. 4 names no dock and keeps the paper's teleporting fork-lift unless
# forklift.mode says body.
scenario:
  name: single-robot-p3dx
  seed: 100
  runs: 1
  duration_s: 7200
  output_dir: out/sim-single-p3dx
  layout: layouts/gen-t1.yaml
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 60
  snapshot_period_s: 1800
  forklift: {period_s: 60, start_s: 60, clearance_m: 1.0, mode: auto}
  network: {latency_s: 0.005, jitter_s: 0.002, loss_probability: 0.02}
  encoders: {profile: p3dx}
  laser: {profile: lms200, beam_count: 181, range_max_m: 8.183, rate_hz: 10}
  time_map: {forgetting_time_s: 600}
  robots:
    - {name: r1, start: auto, brain: delta_mapper}
