#pragma once
// Reading JSON objects field by field with the field's path in every error, so that
// a configuration loader can report "legs.backlash_um[3]: must be >= 0, got -1".
// Errors are thrown as FieldError inside a loader and turned into a result at its
// boundary; they never leave the loader.
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace hexapod::config {

struct FieldError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Fields {
 public:
  // `object` must outlive this reader. `path` names it ("" for the document).
  Fields(const nlohmann::json& object, std::string path);

  bool has(const std::string& key) const;
  const nlohmann::json& raw(const std::string& key) const;  // required, any type
  Fields object(const std::string& key) const;              // required object
  std::optional<Fields> optional_object(const std::string& key) const;

  double number(const std::string& key) const;
  double positive(const std::string& key) const;      // > 0
  double non_negative(const std::string& key) const;  // >= 0
  std::optional<double> optional_number(const std::string& key) const;  // absent or null
  double number_or(const std::string& key, double fallback) const;
  bool boolean_or(const std::string& key, bool fallback) const;
  std::string string(const std::string& key) const;
  std::string string_or(const std::string& key, const std::string& fallback) const;
  long integer_or(const std::string& key, long fallback, long min, long max) const;

  std::vector<double> numbers(const std::string& key, std::size_t count) const;
  template <std::size_t N>
  std::array<double, N> numbers(const std::string& key) const {
    const auto v = numbers(key, N);
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = v[i];
    return out;
  }

  // Every key of the object must be one of `known` (typos are errors, not ignored).
  void only(const std::set<std::string>& known) const;

  std::string path(const std::string& key) const;
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;
  const nlohmann::json& json() const { return object_; }

 private:
  const nlohmann::json& object_;
  std::string path_;
};

std::string describe_json_value(const nlohmann::json& value);  // "-1", "\"abc\"", "null"

}  // namespace hexapod::config
