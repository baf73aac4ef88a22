// libFuzzer target: deltamap-replay's benchmark-relations line parser, on arbitrary bytes.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/replay_relations_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::tools::fuzzRelationLine(data, size);
  return 0;
}
