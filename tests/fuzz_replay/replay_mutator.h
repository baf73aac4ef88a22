#pragma once

// Deterministic input generation for the fuzz replay tests: random bytes and libFuzzer-like
// mutations of seeds (bit flips, interesting bytes, erased / inserted / duplicated ranges,
// spliced seeds) plus, for text formats, numbers replaced by extreme ones.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

namespace deltamap::fuzz_replay {

using Bytes = std::vector<std::uint8_t>;

// Bytes of a string.
inline Bytes toBytes(const std::string& s) { return Bytes(s.begin(), s.end()); }

// The committed seed files of a fuzz target (tests/fuzz/corpus/<target>/), sorted by name.
inline std::vector<Bytes> corpusSeeds(const std::string& target) {
  std::vector<std::filesystem::path> files;
  const std::filesystem::path dir =
      std::filesystem::path(DELTAMAP_SOURCE_DIR) / "tests" / "fuzz" / "corpus" / target;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<Bytes> seeds;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    seeds.emplace_back(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return seeds;
}

// n uniformly random bytes.
inline Bytes randomBytes(std::mt19937* rng, std::size_t n) {
  Bytes out(n);
  for (auto& b : out) b = static_cast<std::uint8_t>((*rng)() & 0xFF);
  return out;
}

// Replaces the decimal number starting at a random digit by an extreme value.
inline void replaceNumber(std::mt19937* rng, Bytes* s) {
  static const char* kNumbers[] = {"0",     "-0",         "1e308",  "-1e308",     "1e-320",
                                   "nan",   "inf",        "-inf",   "2147483648", "-2147483649",
                                   "99999", "1e39",       "0x10",   "1.5",        "-1",
                                   "32768", "4294967296", "3.4e38", "401",        "402"};
  std::vector<std::size_t> digits;
  for (std::size_t i = 0; i < s->size(); ++i) {
    const std::uint8_t c = (*s)[i];
    if (c >= '0' && c <= '9' && (i == 0 || (*s)[i - 1] < '0' || (*s)[i - 1] > '9')) {
      digits.push_back(i);
    }
  }
  if (digits.empty()) return;
  std::size_t start = digits[(*rng)() % digits.size()];
  if (start > 0 && (*s)[start - 1] == '-') --start;
  std::size_t end = start + 1;
  while (end < s->size() && (((*s)[end] >= '0' && (*s)[end] <= '9') || (*s)[end] == '.' ||
                             (*s)[end] == 'e' || (*s)[end] == '-')) {
    ++end;
  }
  const std::string n = kNumbers[(*rng)() % (sizeof(kNumbers) / sizeof(kNumbers[0]))];
  s->erase(s->begin() + static_cast<std::ptrdiff_t>(start),
           s->begin() + static_cast<std::ptrdiff_t>(end));
  s->insert(s->begin() + static_cast<std::ptrdiff_t>(start), n.begin(), n.end());
}

// One to four random mutations of seed; other is spliced in sometimes. Text mode adds number
// replacement and inserts printable characters and separators rather than any byte.
inline Bytes mutate(std::mt19937* rng, const Bytes& seed, const Bytes& other, bool text) {
  Bytes s = seed;
  const int count = 1 + static_cast<int>((*rng)() % 4);
  static const std::uint8_t kInteresting[] = {0x00, 0x01, 0x7F, 0x80, 0xFF, 0xFE, 0x40,
                                              0x10, ' ',  '\n', ':',  '-',  '[',  ']',
                                              '{',  '}',  '#',  '9',  '.',  ','};
  for (int k = 0; k < count; ++k) {
    const std::size_t at = s.empty() ? 0 : (*rng)() % s.size();
    switch ((*rng)() % (text ? 8 : 7)) {
      case 0:
        if (!s.empty()) s[at] ^= static_cast<std::uint8_t>(1u << ((*rng)() % 8));
        break;
      case 1:
        if (!s.empty()) s[at] = kInteresting[(*rng)() % sizeof(kInteresting)];
        break;
      case 2:
        if (!s.empty()) {
          const std::size_t n = 1 + (*rng)() % std::min<std::size_t>(16, s.size() - at);
          s.erase(s.begin() + static_cast<std::ptrdiff_t>(at),
                  s.begin() + static_cast<std::ptrdiff_t>(at + n));
        }
        break;
      case 3: {
        const std::size_t n = 1 + (*rng)() % 8;
        for (std::size_t i = 0; i < n; ++i) {
          const std::uint8_t c = text ? kInteresting[(*rng)() % sizeof(kInteresting)]
                                      : static_cast<std::uint8_t>((*rng)() & 0xFF);
          s.insert(s.begin() + static_cast<std::ptrdiff_t>(std::min(at, s.size())), c);
        }
        break;
      }
      case 4:
        if (!s.empty()) {  // duplicate a range
          const std::size_t n = 1 + (*rng)() % std::min<std::size_t>(64, s.size() - at);
          const Bytes chunk(s.begin() + static_cast<std::ptrdiff_t>(at),
                            s.begin() + static_cast<std::ptrdiff_t>(at + n));
          s.insert(s.begin() + static_cast<std::ptrdiff_t>(at), chunk.begin(), chunk.end());
        }
        break;
      case 5:
        if (!other.empty()) {  // splice: our head, the other's tail
          const std::size_t from = (*rng)() % other.size();
          s.resize(std::min(at, s.size()));
          s.insert(s.end(), other.begin() + static_cast<std::ptrdiff_t>(from), other.end());
        }
        break;
      case 6:
        s.resize(s.empty() ? 0 : at);  // truncate
        break;
      default:
        replaceNumber(rng, &s);
        break;
    }
  }
  return s;
}

// Runs body on every seed and on mutations_per_seed mutations of each, plus random_inputs
// random byte strings of up to max_random_bytes bytes. Returns the number of inputs run.
template <typename Body>
int replay(const std::vector<Bytes>& seeds, int mutations_per_seed, int random_inputs,
           std::size_t max_random_bytes, bool text, std::uint32_t rng_seed, Body body) {
  std::mt19937 rng(rng_seed);
  int runs = 0;
  for (const Bytes& seed : seeds) {
    body(seed.data(), seed.size());
    ++runs;
  }
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    Bytes current = seeds[i];
    for (int m = 0; m < mutations_per_seed; ++m) {
      // Half of the mutations stack on the previous one (deeper changes), half restart.
      const Bytes& base = (m % 2 == 0) ? seeds[i] : current;
      current = mutate(&rng, base, seeds[rng() % seeds.size()], text);
      body(current.data(), current.size());
      ++runs;
    }
  }
  for (int r = 0; r < random_inputs; ++r) {
    const Bytes input = randomBytes(&rng, rng() % (max_random_bytes + 1));
    body(input.data(), input.size());
    ++runs;
  }
  return runs;
}

}  // namespace deltamap::fuzz_replay
