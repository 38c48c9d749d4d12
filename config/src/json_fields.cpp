#include "hexapod/config/json_fields.hpp"

#include <cmath>

namespace hexapod::config {

std::string describe_json_value(const nlohmann::json& value) {
  std::string text = value.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}

Fields::Fields(const nlohmann::json& object, std::string path) : object_(object), path_(std::move(path)) {
  if (!object_.is_object()) throw FieldError((path_.empty() ? "document" : path_) + ": must be a JSON object");
}

std::string Fields::path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

void Fields::fail(const std::string& key, const std::string& message) const {
  throw FieldError(path(key) + ": " + message);
}

bool Fields::has(const std::string& key) const { return object_.contains(key); }

const nlohmann::json& Fields::raw(const std::string& key) const {
  auto it = object_.find(key);
  if (it == object_.end()) fail(key, "is missing");
  return *it;
}

Fields Fields::object(const std::string& key) const {
  const auto& value = raw(key);
  if (!value.is_object()) fail(key, "must be an object, got " + describe_json_value(value));
  return Fields(value, path(key));
}

std::optional<Fields> Fields::optional_object(const std::string& key) const {
  if (!has(key) || object_.at(key).is_null()) return std::nullopt;
  return object(key);
}

double Fields::number(const std::string& key) const {
  const auto& value = raw(key);
  if (!value.is_number()) fail(key, "must be a number, got " + describe_json_value(value));
  const double v = value.get<double>();
  if (!std::isfinite(v)) fail(key, "must be finite");
  return v;
}

double Fields::positive(const std::string& key) const {
  const double v = number(key);
  if (!(v > 0)) fail(key, "must be > 0, got " + describe_json_value(raw(key)));
  return v;
}

double Fields::non_negative(const std::string& key) const {
  const double v = number(key);
  if (v < 0) fail(key, "must be >= 0, got " + describe_json_value(raw(key)));
  return v;
}

std::optional<double> Fields::optional_number(const std::string& key) const {
  if (!has(key) || object_.at(key).is_null()) return std::nullopt;
  return number(key);
}

double Fields::number_or(const std::string& key, double fallback) const {
  return optional_number(key).value_or(fallback);
}

bool Fields::boolean_or(const std::string& key, bool fallback) const {
  if (!has(key)) return fallback;
  const auto& value = raw(key);
  if (!value.is_boolean()) fail(key, "must be true or false, got " + describe_json_value(value));
  return value.get<bool>();
}

std::string Fields::string(const std::string& key) const {
  const auto& value = raw(key);
  if (!value.is_string()) fail(key, "must be a string, got " + describe_json_value(value));
  return value.get<std::string>();
}

std::string Fields::string_or(const std::string& key, const std::string& fallback) const {
  return has(key) ? string(key) : fallback;
}

long Fields::integer_or(const std::string& key, long fallback, long min, long max) const {
  if (!has(key)) return fallback;
  const auto& value = raw(key);
  if (!value.is_number_integer()) fail(key, "must be an integer, got " + describe_json_value(value));
  const long v = value.get<long>();
  if (v < min || v > max)
    fail(key, "must be between " + std::to_string(min) + " and " + std::to_string(max) + ", got " +
                  std::to_string(v));
  return v;
}

std::vector<double> Fields::numbers(const std::string& key, std::size_t count) const {
  const auto& value = raw(key);
  if (!value.is_array() || value.size() != count)
    fail(key, "must be an array of " + std::to_string(count) + " numbers, got " + describe_json_value(value));
  std::vector<double> out;
  for (std::size_t i = 0; i < count; ++i) {
    if (!value[i].is_number() || !std::isfinite(value[i].get<double>()))
      fail(key + "[" + std::to_string(i) + "]", "must be a finite number, got " + describe_json_value(value[i]));
    out.push_back(value[i].get<double>());
  }
  return out;
}

void Fields::only(const std::set<std::string>& known) const {
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    if (!known.contains(it.key())) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      fail(it.key(), "is not a known field (known: " + list + ")");
    }
  }
}

}  // namespace hexapod::config
