// Runs the libFuzzer target tests/fuzz/lms200_stream_fuzz.cpp on fixed pseudo-random inputs in
// the normal suite (gcc, optionally ASan+UBSan), so the target and the decoders it reaches with
// well-framed payloads stay exercised without clang.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

TEST(Lms200StreamFuzzReplayTest, FixedRandomInputsRunClean) {
  std::mt19937 rng(2024);
  std::vector<std::uint8_t> input;
  for (int i = 0; i < 8000; ++i) {
    input.resize(1 + rng() % 1200);
    for (auto& b : input) b = static_cast<std::uint8_t>(rng());
    if (i % 2 == 0) input[0] |= 0x80;  // frame mode: valid CRCs around random payloads
    // Bias half of the framed inputs towards the reply codes the decoders read.
    static const std::uint8_t kCodes[] = {0xA0, 0xB0, 0xB1, 0xBB, 0xF4, 0xF7, 0x90, 0x92, 0x00};
    for (std::size_t k = 1; k + 1 < input.size(); k += 2 + input[k + 1]) {
      if (rng() % 2 == 0) input[k] = kCodes[rng() % 9];
      if (input[k] == 0xB0 || input[k] == 0x30) break;
    }
    EXPECT_EQ(LLVMFuzzerTestOneInput(input.data(), input.size()), 0);
  }
}

}  // namespace
