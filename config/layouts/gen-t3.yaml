# Generated warehouse layout gen-t3 (tuning set, config/matrix/README.md): like issue #11's 36 x 28 m building: racks two pallets deep 0.1 m apart, 3 m aisles, 80 % filled.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-t3.yaml --layout-png gen-t3.png
layout:
  name: gen-t3
  generate: {width_m: 36, height_m: 28, rack_depth_min: 2, rack_depth_max: 2, aisle_min_m: 3, aisle_max_m: 3, gap_min_m: 0.1, gap_max_m: 0.1, fill_min: 0.8, fill_max: 0.8, seed: 13}
