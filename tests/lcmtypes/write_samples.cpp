// Writes the encoded sample of every deltamap message to <dir>/<type>.bin, for the Python and
// Java cross-language tests.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "tests/lcmtypes/sample_messages.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: lcmtypes_write_samples <output-dir>\n");
    return 2;
  }
  const std::string dir = argv[1];
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) {
    std::fprintf(stderr, "cannot create %s: %s\n", dir.c_str(), error.message().c_str());
    return 1;
  }
  int failures = 0;
  deltamap::testing::forEachSample([&](const char* name, const auto& sample) {
    std::vector<unsigned char> bytes(sample.getEncodedSize());
    if (sample.encode(bytes.data(), 0, static_cast<int>(bytes.size())) !=
        static_cast<int>(bytes.size())) {
      std::fprintf(stderr, "cannot encode %s\n", name);
      ++failures;
      return;
    }
    const std::string path = dir + "/" + name + ".bin";
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) {
      std::fprintf(stderr, "cannot write %s\n", path.c_str());
      ++failures;
    }
    if (f != nullptr) std::fclose(f);
  });
  return failures == 0 ? 0 : 1;
}
