// libFuzzer target: deltamapd's snapshot decoder (header checks, crc32, cells) on arbitrary bytes.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/persistence_snapshot_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::daemon::fuzzSnapshotDecode(data, size);
  return 0;
}
