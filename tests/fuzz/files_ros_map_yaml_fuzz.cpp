// libFuzzer target: the ROS map_server YAML metadata parser, on arbitrary bytes.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/files_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::hal::fuzzRosMapYaml(data, size);
  return 0;
}
