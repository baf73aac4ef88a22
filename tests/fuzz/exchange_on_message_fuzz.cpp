// libFuzzer target: the map exchange engine's receive path (daemon::MapExchange::onMessage on
// every channel, then poll), on arbitrary sequences of messages.

#include <cstddef>
#include <cstdint>

#include "tests/fuzz/exchange_on_message_fuzz_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  deltamap::daemon::fuzzExchangeOnMessage(data, size);
  return 0;
}
