# tests/hal/lcm: checked decoding and the LCM HAL backend (over memq://, no network).
deltamap_test(checked_decode_test
  SOURCES checked_decode_test.cpp
  DEPS deltamap_hal_lcm
  LABELS hal lcm)

deltamap_test(lcm_hal_test
  SOURCES lcm_hal_test.cpp
  DEPS deltamap_hal_lcm
  LABELS hal lcm threads
  TIMEOUT 60)

deltamap_test(tile_batch_test
  SOURCES tile_batch_test.cpp
  DEPS deltamap_hal_lcm
  LABELS hal lcm)

deltamap_test(tile_codec_test
  SOURCES tile_codec_test.cpp
  DEPS deltamap_hal_lcm deltamap_test_support ZLIB::ZLIB
  LABELS hal lcm)

deltamap_test(auction_codec_test
  SOURCES auction_codec_test.cpp
  DEPS deltamap_hal_lcm deltamap_test_support
  LABELS hal lcm auction)
