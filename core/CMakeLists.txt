# core/: every algorithm as plain classes; no I/O, threads, clocks or LCM.
# Components may link only Eigen, OpenCV and Ceres (and each other), so CMake itself refuses
# an edge from core to hal/, daemon/ or simulator/.
deltamap_add_parts(types common grid merge scan matching alignment slam delta_mapper motion auction
  coverage)
deltamap_umbrella(deltamap_core deltamap_core_)
