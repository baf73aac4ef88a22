deltamap_add_parts(serial lms200 p2os files carmen sim lcm backends)
