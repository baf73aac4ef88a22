# tests/lcmtypes: the generated bindings in C++ (round trips, sizes, truncation), Python and
# Java (cross-language: both decode the C++ encodings to identical bytes).
deltamap_test(lcmtypes_test
  SOURCES lcmtypes_test.cpp
  DEPS deltamap_lcmtypes
  LABELS lcmtypes)

add_executable(lcmtypes_write_samples write_samples.cpp)
target_link_libraries(lcmtypes_write_samples PRIVATE deltamap_lcmtypes)
target_compile_options(lcmtypes_write_samples PRIVATE ${DELTAMAP_WARNING_FLAGS})
set_target_properties(lcmtypes_write_samples PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

set(_lcm_samples_dir ${CMAKE_CURRENT_BINARY_DIR}/samples)
add_test(NAME lcmtypes_write_samples
  COMMAND $<TARGET_FILE:lcmtypes_write_samples> ${_lcm_samples_dir})
set_tests_properties(lcmtypes_write_samples PROPERTIES FIXTURES_SETUP lcm_samples LABELS "lcmtypes;integration")

# The Debian python (the lcm-gen Python code needs only the standard library).
find_program(DELTAMAP_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(DELTAMAP_SYSTEM_PYTHON)
  add_test(NAME lcmtypes_python_roundtrip
    COMMAND ${DELTAMAP_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python_roundtrip_test.py
            ${DELTAMAP_LCM_PYTHON_DIR} ${_lcm_samples_dir})
  set_tests_properties(lcmtypes_python_roundtrip PROPERTIES
    FIXTURES_REQUIRED lcm_samples LABELS "lcmtypes;integration" TIMEOUT 60)
endif()

if(TARGET deltamap_lcmtypes_jar AND Java_JAVA_EXECUTABLE)
  add_test(NAME lcmtypes_java_load
    COMMAND ${Java_JAVA_EXECUTABLE} -cp ${DELTAMAP_LCM_JAR}:${DELTAMAP_LCMTYPES_JAR}
            ${CMAKE_CURRENT_SOURCE_DIR}/LoadTypes.java ${DELTAMAP_LCMTYPES_JAR}
            ${_lcm_samples_dir})
  set_tests_properties(lcmtypes_java_load PROPERTIES
    FIXTURES_REQUIRED lcm_samples LABELS "lcmtypes;integration" TIMEOUT 120)
endif()

# tools/lcm-spy under a virtual X server, in a private network namespace (needs root for
# unshare, as on CI).
find_program(DELTAMAP_XVFB_RUN xvfb-run)
find_program(DELTAMAP_UNSHARE unshare)
if(TARGET deltamap_lcmtypes_jar AND DELTAMAP_XVFB_RUN AND DELTAMAP_UNSHARE)
  list(LENGTH DELTAMAP_LCM_TYPE_NAMES _lcm_type_count)
  add_test(NAME lcmtypes_lcm_spy_starts
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lcm_spy_test.sh ${PROJECT_SOURCE_DIR}
            ${DELTAMAP_LCMTYPES_JAR} ${_lcm_type_count})
  set_tests_properties(lcmtypes_lcm_spy_starts PROPERTIES LABELS "lcmtypes;integration" TIMEOUT 120)
else()
  message(STATUS "deltamap: xvfb-run or unshare missing: lcm-spy start-up test not registered")
endif()
