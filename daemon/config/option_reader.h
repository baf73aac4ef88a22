#pragma once

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::daemon {

// Reads an options section from YAML with the key path in every error, refuses unknown keys
// (a misspelt key never silently keeps a default) and non-finite numbers. Values absent from
// the YAML keep the defaults already in the options struct (STYLE.md habit 4).
class OptionReader {
 public:
  // `errors` collects one-line messages; `path` is the section's key path ("tracker").
  OptionReader(const YAML::Node& node, std::string path, std::vector<std::string>* errors);

  bool present() const { return node_.IsDefined() && !node_.IsNull(); }
  // Reads `key` into *value if present (types: bool, int, double, std::string, Pose2 as
  // [x, y, theta], std::vector<int> as [1, 2]). Numbers may be constrained to [min, max].
  void read(const char* key, bool* value);
  void read(const char* key, int* value, double min = -1e18, double max = 1e18);
  void read(const char* key, double* value, double min = -1e300, double max = 1e300);
  void read(const char* key, std::string* value);
  void read(const char* key, core::Pose2* value);
  // A sequence of integers ([1, 2, 3]), each within [min, max].
  void read(const char* key, std::vector<int>* value, double min = -1e18, double max = 1e18);
  void read(const char* key, std::int64_t* value, double min = -1e18, double max = 1e18);
  void read(const char* key, std::int16_t* value, double min = -32768, double max = 32767) {
    int v = *value;
    read(key, &v, min, max);
    *value = static_cast<std::int16_t>(v);
  }
  // Visitor interface shared with OptionPrinter (see delta_mapper_config.h).
  template <typename T>
  void value(const char* key, T* v, double min = -1e300, double max = 1e300) {
    if constexpr (std::is_same_v<T, bool> || std::is_same_v<T, std::string> ||
                  std::is_same_v<T, core::Pose2>) {
      read(key, v);
    } else {
      read(key, v, min, max);
    }
  }
  template <typename F>
  void section(const char* key, F&& f) {
    OptionReader c = child(key);
    f(c);
    c.finish();
  }
  // A nested section (an absent key gives an empty reader).
  OptionReader child(const char* key);
  // Reports keys of this section that no read()/child() asked for. Call once at the end.
  void finish();

  const std::string& path() const { return path_; }

 private:
  std::string keyPath(const char* key) const;
  template <typename Int>
  void readInteger(const char* key, Int* value, double min, double max);
  bool fetch(const char* key, YAML::Node* out);

  YAML::Node node_;
  std::string path_;
  std::vector<std::string>* errors_;
  std::set<std::string> used_;
};

// Writes options as YAML with the same visitor interface as OptionReader, for --print-config.
class OptionPrinter {
 public:
  explicit OptionPrinter(YAML::Emitter* out) : out_(out) {}
  template <typename T>
  void value(const char* key, T* v, double = 0, double = 0) {
    *out_ << YAML::Key << key << YAML::Value;
    if constexpr (std::is_same_v<T, core::Pose2>) {
      *out_ << YAML::Flow << YAML::BeginSeq << v->x_m << v->y_m << v->theta_rad << YAML::EndSeq;
    } else if constexpr (std::is_same_v<T, std::int16_t>) {
      *out_ << static_cast<int>(*v);
    } else if constexpr (std::is_same_v<T, std::vector<int>>) {
      *out_ << YAML::Flow << YAML::BeginSeq;
      for (int x : *v) *out_ << x;
      *out_ << YAML::EndSeq;
    } else {
      *out_ << *v;
    }
  }
  template <typename F>
  void section(const char* key, F&& f) {
    *out_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    f(*this);
    *out_ << YAML::EndMap;
  }

 private:
  YAML::Emitter* out_;
};

// Joins collected errors into one Status (the first line names the file).
core::Status errorsToStatus(const std::string& file, const std::vector<std::string>& errors);

}  // namespace deltamap::daemon
