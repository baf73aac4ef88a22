# Generated warehouse layout gen-e2 (evaluation set, config/matrix/README.md): drawn from seed 22 alone.
# The generator (simulator/world/layout_generator.h) makes it from these parameters, the same
# every time. Picture: build/bin/deltamap-sim config/single-robot-p3dx.yaml --layout config/layouts/gen-e2.yaml --layout-png gen-e2.png
layout:
  name: gen-e2
  generate: {seed: 22}
