map_builder:
  max_match_range_m: 25
  loop:
    window_sigmas: 2.5
    matcher:
      levels: 5
