# tools/: command-line programs for people (deltamap-map, deltamap-laser, deltamap-base, ...).
deltamap_add_parts(deltamap_map deltamap_laser deltamap_base deltamap_replay deltamap_view
  deltamap_align_suite deltamap_coverage)
