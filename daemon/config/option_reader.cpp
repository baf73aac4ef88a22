#include "daemon/config/option_reader.h"

#include <sstream>

namespace deltamap::daemon {

OptionReader::OptionReader(const YAML::Node& node, std::string path,
                           std::vector<std::string>* errors)
    : node_(node), path_(std::move(path)), errors_(errors) {
  if (present() && !node_.IsMap()) {
    errors_->push_back((path_.empty() ? std::string("top level") : path_) +
                       ": expected a mapping of keys");
    node_ = YAML::Node();
  }
}

std::string OptionReader::keyPath(const char* key) const {
  return path_.empty() ? std::string(key) : path_ + "." + key;
}

bool OptionReader::fetch(const char* key, YAML::Node* out) {
  used_.insert(key);
  if (!present()) return false;
  const YAML::Node v = node_[key];
  if (!v.IsDefined() || v.IsNull()) return false;
  *out = v;
  return true;
}

void OptionReader::read(const char* key, bool* value) {
  YAML::Node v;
  if (!fetch(key, &v)) return;
  try {
    *value = v.as<bool>();
  } catch (const YAML::Exception&) {
    errors_->push_back(keyPath(key) + ": expected true or false");
  }
}

template <typename Int>
void OptionReader::readInteger(const char* key, Int* value, double min, double max) {
  YAML::Node v;
  if (!fetch(key, &v)) return;
  try {
    const long long x = v.as<long long>();
    if (x < min || x > max) {
      std::ostringstream s;
      s << keyPath(key) << ": " << x << " is outside [" << min << ", " << max << "]";
      errors_->push_back(s.str());
      return;
    }
    *value = static_cast<Int>(x);
  } catch (const YAML::Exception&) {
    errors_->push_back(keyPath(key) + ": expected an integer");
  }
}

void OptionReader::read(const char* key, int* value, double min, double max) {
  readInteger(key, value, min, max);
}

void OptionReader::read(const char* key, std::int64_t* value, double min, double max) {
  readInteger(key, value, min, max);
}

void OptionReader::read(const char* key, double* value, double min, double max) {
  YAML::Node v;
  if (!fetch(key, &v)) return;
  try {
    const double x = v.as<double>();
    if (!std::isfinite(x)) {
      errors_->push_back(keyPath(key) + ": must be a finite number");
      return;
    }
    if (x < min || x > max) {
      std::ostringstream s;
      s << keyPath(key) << ": " << x << " is outside [" << min << ", " << max << "]";
      errors_->push_back(s.str());
      return;
    }
    *value = x;
  } catch (const YAML::Exception&) {
    errors_->push_back(keyPath(key) + ": expected a number");
  }
}

void OptionReader::read(const char* key, std::string* value) {
  YAML::Node v;
  if (!fetch(key, &v)) return;
  if (!v.IsScalar()) {
    errors_->push_back(keyPath(key) + ": expected a string");
    return;
  }
  *value = v.as<std::string>();
}

void OptionReader::read(const char* key, core::Pose2* value) {
  YAML::Node v;
  if (!fetch(key, &v)) return;
  try {
    if (!v.IsSequence() || v.size() != 3) throw YAML::Exception(YAML::Mark(), "");
    const core::Pose2 p{v[0].as<double>(), v[1].as<double>(), v[2].as<double>()};
    if (!p.isFinite()) {
      errors_->push_back(keyPath(key) + ": pose must be finite [x, y, theta]");
      return;
    }
    *value = p;
  } catch (const YAML::Exception&) {
    errors_->push_back(keyPath(key) + ": expected a pose [x_m, y_m, theta_rad]");
  }
}

void OptionReader::read(const char* key, std::vector<int>* value, double min, double max) {
  YAML::Node v;
  if (!fetch(key, &v)) return;
  if (!v.IsSequence()) {
    errors_->push_back(keyPath(key) + ": expected a list of integers [a, b, ...]");
    return;
  }
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    try {
      const long long x = v[i].as<long long>();
      if (x < min || x > max) {
        std::ostringstream s;
        s << keyPath(key) << ": " << x << " is outside [" << min << ", " << max << "]";
        errors_->push_back(s.str());
        return;
      }
      out.push_back(static_cast<int>(x));
    } catch (const YAML::Exception&) {
      errors_->push_back(keyPath(key) + ": expected a list of integers [a, b, ...]");
      return;
    }
  }
  *value = out;
}

OptionReader OptionReader::child(const char* key) {
  used_.insert(key);
  YAML::Node v;
  if (present()) v = node_[key];
  return OptionReader(v, keyPath(key), errors_);
}

void OptionReader::finish() {
  if (!present()) return;
  for (const auto& kv : node_) {
    if (!kv.first.IsScalar()) {  // e.g. `{}: 1` or `[a]: 1`; as<std::string>() would throw
      errors_->push_back((path_.empty() ? std::string("top level") : path_) +
                         ": a key is not a plain name");
      continue;
    }
    const std::string key = kv.first.as<std::string>();
    if (used_.count(key) == 0) errors_->push_back(keyPath(key.c_str()) + ": unknown key");
  }
}

core::Status errorsToStatus(const std::string& file, const std::vector<std::string>& errors) {
  if (errors.empty()) return core::Status::ok();
  std::string message = file + ": " + errors.front();
  if (errors.size() > 1) {
    message += " (and " + std::to_string(errors.size() - 1) + " more:";
    for (std::size_t i = 1; i < errors.size(); ++i) message += " " + errors[i] + ";";
    message += ")";
  }
  return core::invalidArgument(message);
}

}  // namespace deltamap::daemon
