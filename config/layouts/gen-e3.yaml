# Generated warehouse layout gen-e3 (evaluation set, config/matrix/README.md): like issue #11's 40 x 30 m building: single rows 0.1 m apart, 3-4 m aisles, a partition wall, staging with pillars, 60 % filled.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-e3.yaml --layout-png gen-e3.png
layout:
  name: gen-e3
  generate: {width_m: 40, height_m: 30, rack_depth_min: 1, rack_depth_max: 1, aisle_min_m: 3, aisle_max_m: 4, gap_min_m: 0.1, gap_max_m: 0.1, partition_probability: 1, fill_min: 0.6, fill_max: 0.6, seed: 23}
