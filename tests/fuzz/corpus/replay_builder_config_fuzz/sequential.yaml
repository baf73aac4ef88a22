map_builder:
  sequential:
    neighbours: 4
    local_matcher:
      resolution_m: 0.04
  drift:
    rotation_per_m: 0.02
