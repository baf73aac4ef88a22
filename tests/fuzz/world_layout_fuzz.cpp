// libFuzzer target: the simulator's warehouse layout parser (YAML → Layout) and slot
// expansion, on arbitrary text.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/world_layout_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::sim::fuzzLayout(data, size);
  return 0;
}
