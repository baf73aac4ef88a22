// libFuzzer target: the P2OS stream parser and every decoder (SIP, CONFIGpac, SYNC2 reply,
// ENCODERpac, client commands) plus the odometry integrator, on arbitrary bytes.

#include <cstddef>
#include <cstdint>

#include "tests/hal/p2os/p2os_stream_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::hal::p2os::fuzzP2osStream(data, size);
  return 0;
}
