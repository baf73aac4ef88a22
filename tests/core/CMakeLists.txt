deltamap_add_parts(types grid merge scan matching alignment delta_mapper motion auction coverage)
