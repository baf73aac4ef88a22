# deltamapd on a real robot: a SICK LMS200 and a Pioneer P3-DX on USB serial adapters.
#   deltamapd /etc/deltamapd/robot.yaml --check-config   # check, then run it from systemd
# Every key and its default: deltamapd robot.yaml --print-config. Relative paths are resolved
# against this file's folder. Units are in the key names.
robot_id: 1
map_file: map.yaml                 # the site's prior map M0 (ROS map_server YAML + PGM)
initial_pose: [0.0, 0.0, 0.0]      # where the robot stands in the map at start [x_m, y_m, theta_rad]
# ttl=1 reaches the team mates on the robots' LAN; ttl=0 keeps the traffic on this computer.
lcm_url: "udpm://239.255.76.67:7667?ttl=1"
hal:
  laser: serial
  laser_port: /dev/ttyUSB0
  laser_baud: 500000               # 500 kbaud needs an RS-422 adapter; 38400 on plain RS-232
  laser_angle_deg: 180
  laser_resolution_deg: 0.5        # 361 beams, 37.5 scans/s (two interlaced 75 Hz sweeps)
  laser_units: mm                  # 8.18 m maximum range, 1 mm resolution
  base: serial
  base_port: /dev/ttyUSB1
  base_baud: 9600
mapping:
  tracker:
    T_robot_laser: [0.16, 0.0, 0.0]  # the laser's mounting pose on the robot
motion:
  scan_period_s: 0.026667          # 1 / 37.5 Hz
  cruise_v_mps: 0.4
persistence:
  snapshot_dir: /var/lib/deltamapd/snapshots
  snapshot_period_s: 60
  output_dir: /var/lib/deltamapd/maps
