// Errors of the capture layer are values: a Status (ok, or a code and a message) and a
// Result<T> holding either a value or a failed Status. Python sees them as exceptions:
// CaptureError(OSError) and its subclasses DeviceLost and CaptureTimeout.
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace omnipolar::capture {

enum class ErrorCode {
  kOk = 0,
  kInvalidArgument,  // bad configuration, unknown URI, bad parameter
  kWrongState,       // a call the state machine does not allow now; nothing changed
  kNotFound,         // no such device
  kTimeout,          // no frame within the timeout
  kDeviceLost,       // the device went away (unplugged, network down, server killed)
  kIoError,          // any other failure of the device or the system
  kUnsupported,      // the backend or device cannot do it
};

const char* ErrorCodeName(ErrorCode code);

class Status {
 public:
  Status() = default;
  Status(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status Ok() { return {}; }

  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }
  std::string ToString() const;

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
};

template <typename T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}          // NOLINT: implicit, like std::expected
  Result(Status status) : status_(std::move(status)) {}  // NOLINT

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() { return *value_; }
  const T& value() const { return *value_; }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }

 private:
  std::optional<T> value_;
  Status status_;
};

}  // namespace omnipolar::capture
