deltamap_test(lms200_test
  SOURCES lms200_codec_test.cpp stream_parser_test.cpp lms200_driver_test.cpp
  DEPS deltamap_hal_lms200
  LABELS hal)
