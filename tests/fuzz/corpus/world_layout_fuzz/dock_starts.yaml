layout:
  name: docked
  width_m: 12
  height_m: 8
  outer_wall_thickness_m: 0.2
  forklift_dock: [9, 4, 90]
  starts: [[2, 2, 0], [3, 6, 180]]
  blocks:
    - {rect: [3, 0.2, 4, 2], slot_m: [1, 1], access: all}
