// libFuzzer target: the map builder's option reader (a "map_builder:" YAML section).

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/replay_builder_config_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::tools::fuzzBuilderOptions(data, size);
  return 0;
}
