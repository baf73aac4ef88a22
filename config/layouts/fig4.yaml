# The warehouse of the paper's Figure 4: 35 × 35 m with outer walls, four 10 × 10 m storage
# blocks of 1 × 1 m containers, 5 m corridors (5 + 10 + 5 + 10 + 5 = 35). The forklift
# changes only the perimeter containers of each block (the ones a laser can see).
layout:
  name: paper-fig4
  width_m: 35
  height_m: 35
  resolution_m: 0.05
  outer_wall_thickness_m: 0.25
  initial_fill: 1.0
  blocks:
    - {rect: [5, 5, 10, 10], slot_m: [1, 1], access: perimeter}
    - {rect: [5, 20, 10, 10], slot_m: [1, 1], access: perimeter}
    - {rect: [20, 5, 10, 10], slot_m: [1, 1], access: perimeter}
    - {rect: [20, 20, 10, 10], slot_m: [1, 1], access: perimeter}
  # Start poses for robots with `start: auto` (those of config/test1.yaml).
  starts: [[2.5, 2.5, 0], [17.5, 17.5, 90], [32.5, 32.5, 180]]
