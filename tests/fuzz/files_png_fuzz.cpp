// libFuzzer target: the PNG decoder (OpenCV) behind our IHDR checks, and the encoder, on arbitrary
// bytes.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/files_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::hal::fuzzPng(data, size);
  return 0;
}
