#pragma once
// What a refused or failed request says: a reason code for programs and a sentence
// for people that names what, which value and which limit.
#include <optional>
#include <string>
#include <utility>

namespace hexapod::dev {

// Reason codes (the `reason` of a protocol error). Stable: clients match on them.
namespace reason {
inline constexpr const char* kBadRequest = "BAD_REQUEST";            // malformed request
inline constexpr const char* kUnknownDevice = "UNKNOWN_DEVICE";
inline constexpr const char* kUnknownAttribute = "UNKNOWN_ATTRIBUTE";
inline constexpr const char* kUnknownCommand = "UNKNOWN_COMMAND";
inline constexpr const char* kInvalidValue = "INVALID_VALUE";        // wrong type, NaN, not finite
inline constexpr const char* kOutOfRange = "OUT_OF_RANGE";           // axis range, leg stroke, ...
inline constexpr const char* kReadOnly = "READ_ONLY";
inline constexpr const char* kNotAllowed = "NOT_ALLOWED";            // not in this state (MOVING, FAULT, OFF)
inline constexpr const char* kNotHomed = "NOT_HOMED";
inline constexpr const char* kDriveError = "DRIVE_ERROR";
inline constexpr const char* kTimeout = "TIMEOUT";
inline constexpr const char* kLocked = "LOCKED";
inline constexpr const char* kPermissionDenied = "PERMISSION_DENIED";
inline constexpr const char* kLineTooLong = "LINE_TOO_LONG";
inline constexpr const char* kInternal = "INTERNAL";
}  // namespace reason

struct Error {
  std::string reason;  // one of reason::k...
  std::string desc;    // "z = 100 mm is above the maximum 40 mm"
};

// A value or an error; never both, never neither.
template <class T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}
  Result(Error error) : error_(std::move(error)) {}
  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  const T& value() const { return *value_; }
  T& value() { return *value_; }
  const Error& error() const { return error_; }

 private:
  std::optional<T> value_;
  Error error_;
};

struct Done {};  // the value of a Result that carries nothing
using Status = Result<Done>;
inline Status ok_status() { return Done{}; }

}  // namespace hexapod::dev
