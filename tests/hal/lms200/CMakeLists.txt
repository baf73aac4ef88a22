deltamap_test(lms200_test
  SOURCES lms200_codec_test.cpp stream_parser_test.cpp lms200_driver_test.cpp
          lms200_fuzz_replay_test.cpp ${PROJECT_SOURCE_DIR}/tests/fuzz/lms200_stream_fuzz.cpp
  DEPS deltamap_hal_lms200
  LABELS hal)
