# core/merge: Hough-spectrum map alignment (Carpin 2008), Δ-map merge, team merge (paper §3.1).
deltamap_library(deltamap_core_merge
  SOURCES hough_spectrum.cpp map_aligner.cpp delta_merge.cpp team_merge.cpp
  PUBLIC_DEPS deltamap_core_grid deltamap_core_types ${OpenCV_LIBS})
