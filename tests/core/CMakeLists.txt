deltamap_add_parts(types grid merge scan matching alignment slam delta_mapper motion auction coverage)
