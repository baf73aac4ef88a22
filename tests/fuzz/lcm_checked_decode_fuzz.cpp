// libFuzzer target: checked decoding and validation of every deltamap LCM message type, on
// arbitrary bytes (the first byte picks the type).

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/lcm_checked_decode_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::hal::fuzzCheckedDecode(data, size);
  return 0;
}
