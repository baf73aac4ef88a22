// libFuzzer target: the deltamapd / simulator mapping option reader (YAML → DeltaMapperOptions)
// and printer, on arbitrary text.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/config_delta_mapper_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::daemon::fuzzDeltaMapperOptions(data, size);
  return 0;
}
