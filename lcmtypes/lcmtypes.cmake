# Generates the deltamap LCM bindings at build time (never committed):
#   C++    -> <build>/lcmtypes/cpp/deltamap/*.hpp   (target deltamap_lcmtypes, INTERFACE)
#   Java   -> <build>/deltamap_lcmtypes.jar           (for lcm-spy; needs javac, else skipped)
#   Python -> <build>/lcmtypes/python/deltamap/*.py   (standalone encode/decode, no lcm module)
set(DELTAMAP_LCM_TYPE_NAMES
  header_t map_geometry_t map_tiles_t tile_digest_t tile_request_t pose_t laser_scan_t
  odometry_t velocity_command_t sim_clock_t robot_status_t auction_call_t bid_t award_t
  award_ack_t goal_t
  CACHE INTERNAL "deltamap LCM types, one lcmtypes/deltamap/<name>.lcm each")

set(DELTAMAP_LCM_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR})
set(DELTAMAP_LCM_CPP_DIR ${DELTAMAP_LCM_GEN_DIR}/cpp)
set(DELTAMAP_LCM_JAVA_DIR ${DELTAMAP_LCM_GEN_DIR}/java)
set(DELTAMAP_LCM_PYTHON_DIR ${DELTAMAP_LCM_GEN_DIR}/python CACHE INTERNAL
    "Generated Python deltamap LCM types (add to PYTHONPATH)")
set(DELTAMAP_LCMTYPES_JAR ${PROJECT_BINARY_DIR}/deltamap_lcmtypes.jar CACHE INTERNAL
    "Jar of the deltamap LCM types for lcm-spy")

set(_lcm_sources "")
set(_lcm_cpp "")
set(_lcm_java "")
set(_lcm_python ${DELTAMAP_LCM_PYTHON_DIR}/deltamap/__init__.py)
foreach(type ${DELTAMAP_LCM_TYPE_NAMES})
  list(APPEND _lcm_sources ${CMAKE_CURRENT_SOURCE_DIR}/deltamap/${type}.lcm)
  list(APPEND _lcm_cpp ${DELTAMAP_LCM_CPP_DIR}/deltamap/${type}.hpp)
  list(APPEND _lcm_java ${DELTAMAP_LCM_JAVA_DIR}/deltamap/${type}.java)
  list(APPEND _lcm_python ${DELTAMAP_LCM_PYTHON_DIR}/deltamap/${type}.py)
endforeach()

add_custom_command(
  OUTPUT ${_lcm_cpp}
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${DELTAMAP_LCM_CPP_DIR} ${_lcm_sources}
  DEPENDS ${_lcm_sources}
  COMMENT "lcm-gen --cpp deltamap types"
  VERBATIM)
add_custom_target(deltamap_lcmtypes_cpp DEPENDS ${_lcm_cpp})

add_library(deltamap_lcmtypes INTERFACE)
target_include_directories(deltamap_lcmtypes SYSTEM INTERFACE ${DELTAMAP_LCM_CPP_DIR})
target_link_libraries(deltamap_lcmtypes INTERFACE PkgConfig::LCM)
add_dependencies(deltamap_lcmtypes deltamap_lcmtypes_cpp)

# Python: the old __init__.py is removed first, since lcm-gen only appends to an existing one.
add_custom_command(
  OUTPUT ${_lcm_python}
  COMMAND ${CMAKE_COMMAND} -E rm -f ${DELTAMAP_LCM_PYTHON_DIR}/deltamap/__init__.py
  COMMAND ${LCM_GEN} --python --ppath ${DELTAMAP_LCM_PYTHON_DIR} ${_lcm_sources}
  DEPENDS ${_lcm_sources}
  COMMENT "lcm-gen --python deltamap types"
  VERBATIM)
add_custom_target(deltamap_lcmtypes_python ALL DEPENDS ${_lcm_python})

set(_lcm_jar_path "")
foreach(candidate /usr/share/java/lcm.jar /usr/local/share/java/lcm.jar)
  if(EXISTS ${candidate} AND NOT _lcm_jar_path)
    set(_lcm_jar_path ${candidate})
  endif()
endforeach()
if(Java_JAVAC_EXECUTABLE AND Java_JAR_EXECUTABLE AND _lcm_jar_path)
  set(DELTAMAP_LCM_JAR ${_lcm_jar_path} CACHE INTERNAL "LCM's own jar (lcm.jar)")
  set(_lcm_classes ${DELTAMAP_LCM_GEN_DIR}/java_classes)
  add_custom_command(
    OUTPUT ${_lcm_java}
    COMMAND ${LCM_GEN} --java --jpath ${DELTAMAP_LCM_JAVA_DIR} ${_lcm_sources}
    DEPENDS ${_lcm_sources}
    COMMENT "lcm-gen --java deltamap types"
    VERBATIM)
  add_custom_command(
    OUTPUT ${DELTAMAP_LCMTYPES_JAR}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${_lcm_classes}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_lcm_classes}
    COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -encoding UTF-8 -cp ${_lcm_jar_path}
            -d ${_lcm_classes} ${_lcm_java}
    COMMAND ${Java_JAR_EXECUTABLE} cf ${DELTAMAP_LCMTYPES_JAR} -C ${_lcm_classes} .
    DEPENDS ${_lcm_java}
    COMMENT "javac + jar -> deltamap_lcmtypes.jar"
    VERBATIM)
  add_custom_target(deltamap_lcmtypes_jar ALL DEPENDS ${DELTAMAP_LCMTYPES_JAR})
else()
  set(DELTAMAP_LCM_JAR "" CACHE INTERNAL "LCM's own jar (lcm.jar)")
  message(STATUS "deltamap: javac, jar or lcm.jar not found: deltamap_lcmtypes.jar (lcm-spy) skipped")
endif()
