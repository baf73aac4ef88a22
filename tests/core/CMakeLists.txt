deltamap_add_parts(types grid merge scan matching alignment exchange coverage auction delta_mapper)
