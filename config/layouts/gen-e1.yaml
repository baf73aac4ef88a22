# Generated warehouse layout gen-e1 (evaluation set, config/matrix/README.md): drawn from seed 21 alone.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-e1.yaml --layout-png gen-e1.png
layout:
  name: gen-e1
  generate: {seed: 21}
