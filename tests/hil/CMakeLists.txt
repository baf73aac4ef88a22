deltamap_add_parts(lms200 p2os)
