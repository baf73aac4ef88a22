// libFuzzer target: the PGM (P5/P2) decoder and encoder, on arbitrary bytes.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/files_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::hal::fuzzPgm(data, size);
  return 0;
}
