# lcmtypes/: message definitions; generated bindings (C++, Java, Python) never committed.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/lcmtypes.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/lcmtypes.cmake)
endif()
