# packaging/: what `make package` puts into the Debian package (CPack DEB): the programs, the
# sample configurations, the systemd unit, the lcm-spy jar and its launcher.
include(GNUInstallDirs)
set(_deltamap_programs deltamapd deltamap-world deltamap_sim deltamap_map deltamap_replay
    deltamap-laser deltamap-base deltamap-lms200-emulator deltamap-p2os-emulator)
foreach(program ${_deltamap_programs})
  if(NOT TARGET ${program})
    message(FATAL_ERROR "packaging: program target '${program}' does not exist")
  endif()
endforeach()
install(TARGETS ${_deltamap_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/ DESTINATION ${CMAKE_INSTALL_DATADIR}/deltamap/config
        FILES_MATCHING PATTERN "*.yaml")
# The robot's configuration (a conffile: upgrades keep local edits).
install(FILES ${PROJECT_SOURCE_DIR}/config/deltamapd/robot-serial.yaml
        DESTINATION /etc/deltamapd RENAME robot.yaml)
install(FILES systemd/deltamapd@.service DESTINATION /lib/systemd/system)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/tools/lcm-spy DESTINATION ${CMAKE_INSTALL_DATADIR}/deltamap)
install(PROGRAMS deltamap-lcm-spy DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET deltamap_lcmtypes_jar)
  install(FILES ${DELTAMAP_LCMTYPES_JAR} DESTINATION ${CMAKE_INSTALL_DATADIR}/deltamap)
else()
  message(STATUS "packaging: no deltamap_lcmtypes.jar (javac missing): the package has no lcm-spy types")
endif()
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME deltamap)
set(CPACK_PACKAGE_VENDOR "deltamap")
set(CPACK_PACKAGE_CONTACT "deltamap maintainers <maintainers@deltamap.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Multi-robot map updating daemon (deltamapd), simulator and tools")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# Shared-library dependencies from dpkg-shlibdeps; lcm-spy needs a Java runtime and liblcm-java.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "liblcm-bin")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "default-jre-headless, liblcm-java, libjchart2d-java")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_SOURCE_DIR}/debian/conffiles
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst ${CMAKE_CURRENT_SOURCE_DIR}/debian/prerm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
