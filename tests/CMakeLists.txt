# tests/: mirrors the tree, one <module>_test.cpp per module.
deltamap_add_parts(support core hal lcmtypes simulator daemon tools hil fuzz_replay team)
