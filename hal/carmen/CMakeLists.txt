deltamap_library(
    deltamap_hal_carmen SOURCES carmen_log.cpp PUBLIC_DEPS deltamap_core_types DEPS ZLIB::ZLIB)
