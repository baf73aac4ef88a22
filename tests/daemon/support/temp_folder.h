#pragma once

#include <stdlib.h>

#include <filesystem>
#include <string>

namespace deltamap::daemon::testing {

// A unique folder under the system temp directory, removed with its contents on destruction
// (CTest runs tests in parallel: no fixed names).
class TempFolder {
 public:
  explicit TempFolder(const char* tag = "deltamapd") {
    std::string pattern =
        (std::filesystem::temp_directory_path() / (std::string(tag) + "_XXXXXX")).string();
    path_ = mkdtemp(pattern.data()) ? pattern : std::string();
  }
  ~TempFolder() {
    std::error_code ignored;
    if (!path_.empty()) std::filesystem::remove_all(path_, ignored);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;

  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace deltamap::daemon::testing
