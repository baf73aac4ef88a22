// libFuzzer target: the warehouse layout generator's parameters (bytes → options → layout,
// every generated layout checked).

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/world_generator_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  (void)deltamap::sim::fuzzLayoutGenerator(data, size);
  return 0;
}
