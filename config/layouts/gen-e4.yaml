# Generated warehouse layout gen-e4 (evaluation set, config/matrix/README.md): drawn from seed 24 alone.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-e4.yaml --layout-png gen-e4.png
layout:
  name: gen-e4
  generate: {seed: 24}
