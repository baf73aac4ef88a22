layout:
  name: small
  width_m: 12
  height_m: 8
  resolution_m: 0.1
  outer_wall_thickness_m: 0.25
  initial_fill: 0.5
  blocks:
    - {rect: [1, 1, 4, 3], slot_m: [1, 1], gap_m: 0.2, access: perimeter}
    - {rect: [6, 1, 2, 2], slot_m: [0.5, 1], access: all}
