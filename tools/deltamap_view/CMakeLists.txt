# deltamap-view: the team's live picture and figures against the world server's truth, drawn
# from the LCM channels (TeamMonitor is transport-agnostic; main.cpp is the LCM loop). A window
# needs OpenCV's highgui (libopencv-highgui-dev); without it the tool runs headless.
deltamap_library(deltamap_tools_view
  SOURCES team_monitor.cpp plots.cpp
  PUBLIC_DEPS deltamap_daemon_exchange deltamap_simulator_world_server deltamap_hal_lcm
              deltamap_core_grid opencv_core opencv_imgproc opencv_imgcodecs)
deltamap_executable(deltamap_view
  SOURCES main.cpp
  DEPS deltamap_tools_view CLI11::CLI11)
set_target_properties(deltamap_view PROPERTIES OUTPUT_NAME deltamap-view)
if(TARGET opencv_highgui)
  target_link_libraries(deltamap_view PRIVATE opencv_highgui)
  target_compile_definitions(deltamap_view PRIVATE DELTAMAP_VIEW_HAVE_HIGHGUI)
else()
  message(STATUS "deltamap-view: OpenCV highgui not found; the tool runs headless only")
endif()
