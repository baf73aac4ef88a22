# The alignment suite: its generator, and a slice of the evaluation set (about a minute in
# Release; labelled slow, so the sanitizer pass skips it).
deltamap_test(tools_align_suite_test
  SOURCES align_suite_test.cpp
  DEPS deltamap_tools_align_suite
  LABELS tools slow
  TIMEOUT 900)
add_dependencies(tools_align_suite_test deltamap_align_suite)
