#pragma once

#include <optional>
#include <string>
#include <utility>

namespace deltamap::core {

// Broad category of an error, so callers can react without parsing messages.
enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // the input is malformed or out of its documented range
  kOutOfRange,       // a size or index exceeds a configured limit
  kNotFound,         // a file, key or device is missing
  kFailedPrecondition,
  kIoError,      // the outside world failed (file, device)
  kTimeout,      // nothing arrived in time
  kDataLoss,     // checksum / CRC failure, truncated data
  kUnavailable,  // a device or peer does not answer
  kInternal,
};

// Returns a short stable name for a status code ("invalid_argument", ...).
const char* statusCodeName(StatusCode code);

// Result of an operation that can fail on bad input: a code plus a one-line human message.
// Errors carry a message string, so they allocate; the real-time path uses plain enum results.
class Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status ok() { return Status(); }
  bool isOk() const { return code_ == StatusCode::kOk; }
  explicit operator bool() const { return isOk(); }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "invalid_argument: <message>", or "ok".
  std::string toString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status invalidArgument(std::string message) {
  return Status(StatusCode::kInvalidArgument, std::move(message));
}
inline Status outOfRange(std::string message) {
  return Status(StatusCode::kOutOfRange, std::move(message));
}
inline Status dataLoss(std::string message) {
  return Status(StatusCode::kDataLoss, std::move(message));
}

// Either a value or an error Status (C++17 stand-in for std::expected).
template <typename T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}          // NOLINT: implicit by design
  Result(Status status) : status_(std::move(status)) {}  // NOLINT: implicit by design

  bool isOk() const { return value_.has_value(); }
  explicit operator bool() const { return isOk(); }
  const Status& status() const { return status_; }
  const T& value() const& { return *value_; }
  T& value() & { return *value_; }
  T&& value() && { return std::move(*value_); }
  const T& operator*() const& { return *value_; }
  T& operator*() & { return *value_; }
  const T* operator->() const { return &*value_; }
  T* operator->() { return &*value_; }

 private:
  std::optional<T> value_;
  Status status_;
};

}  // namespace deltamap::core
