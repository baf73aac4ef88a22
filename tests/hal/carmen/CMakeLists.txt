deltamap_test(hal_carmen_test SOURCES carmen_log_test.cpp DEPS deltamap_hal_carmen ZLIB::ZLIB)
