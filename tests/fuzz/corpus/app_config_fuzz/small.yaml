robot_id: 3
map_file: map.yaml
initial_pose: [1, 2, 0.5]
hal: {laser: lcm, base: lcm}
motion: {cruise_v_mps: 0.3}
loop: {scan_wait_ms: 50}
exchange: {max_peers: 4}
persistence: {snapshot_dir: snaps, snapshot_period_s: 10}
