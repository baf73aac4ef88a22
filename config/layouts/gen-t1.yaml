# Generated warehouse layout gen-t1 (tuning set, config/matrix/README.md): drawn from seed 11 alone.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-t1.yaml --layout-png gen-t1.png
layout:
  name: gen-t1
  generate: {seed: 11}
