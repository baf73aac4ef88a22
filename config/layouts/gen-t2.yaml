# Generated warehouse layout gen-t2 (tuning set, config/matrix/README.md): drawn from seed 12 alone.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-t2.yaml --layout-png gen-t2.png
layout:
  name: gen-t2
  generate: {seed: 12}
