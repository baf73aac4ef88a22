// libFuzzer target: the CARMEN log line parser (FLASER, ROBOTLASER1, ODOM) and its writers, on
// arbitrary bytes.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/carmen_line_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::hal::fuzzCarmenLine(data, size);
  return 0;
}
