# deltamapd as robot r1 of the simulated warehouse team (config/demo.yaml), its laser, base
# and clock served by deltamap-world over LCM at a multiple of real time:
#   deltamap-world config/demo.yaml --speed 5 --out demo-out/world &
#   deltamapd config/deltamapd/sim-r1.yaml
# deltamap-world serves the scenario's robot i as robot id i (--first-id 1) and writes the
# robots' prior map M0 as world_initial.yaml into its --out folder; --map points elsewhere.
# Relative paths are resolved against this file's folder (here: the repository's demo-out/).
robot_id: 1
map_file: ../../demo-out/world/world_initial.yaml
initial_pose: [2.5, 2.5, 0.0]   # the scenario's start (heading in radians)
lcm_url: "udpm://239.255.76.67:7667?ttl=0"
hal:
  laser: lcm
  base: lcm
  channel_prefix: SIM
mapping:
  time_map: {forgetting_time_s: 600}
  tracker:
    T_robot_laser: [0.16, 0.0, 0.0]   # laser.mount_x_m of the scenario
motion:
  seed: 1
  scan_period_s: 0.1                  # the scenario's 10 Hz laser
  # The paper's coverage (time-map goals shared out by the auction, wavefront paths, the path
  # follower; the wander as fall-back): uncomment on every robot of the team, with the same team.
  # policy: coverage
  # coverage:
  #   team: [1, 2, 3]                   # every robot id of the team (the auctioneer rotation)
  #   start_s: 60                       # wander first (the paper's rovers), then cover
  #   robot_radius_m: 0.25
persistence:
  snapshot_dir: ../../demo-out/r1/snapshots
  snapshot_period_s: 60
  output_dir: ../../demo-out/r1
