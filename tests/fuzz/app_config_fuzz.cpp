// libFuzzer target: deltamapd's whole configuration reader and printer on arbitrary text.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/app_config_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::daemon::fuzzDaemonConfig(data, size);
  return 0;
}
