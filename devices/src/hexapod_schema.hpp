#pragma once
// The hexapod device's schema: every attribute and command, one row each, declared once
// at construction (docs/architecture.md: how to add one). A row's handler calls a
// named function of the part that owns the concept. The rows are in three files:
// hexapod_schema.cpp (axes, legs, frames, limits), hexapod_schema_state.cpp (state,
// diagnostics, the recorder), hexapod_schema_commands.cpp (the commands).
#include <functional>
#include <mutex>
#include <string>

#include "device_parts.hpp"

namespace hexapod::dev {

void declare_hexapod_schema(DeviceParts& d);

void declare_state_rows(DeviceParts& d);
void declare_command_rows(DeviceParts& d);

// Helpers for the repeated shapes of rows.
inline AttributeInfo info(std::string name, std::string type, std::string unit, std::string description) {
  AttributeInfo i;
  i.name = std::move(name);
  i.type = std::move(type);
  i.unit = std::move(unit);
  i.format = "%.6f";
  i.description = std::move(description);
  return i;
}

inline Status ok_if(const Result<Json>& r) { return r ? ok_status() : Status(r.error()); }

// The most common row: a value read with the device mutex held, no quality of its own.
template <class Value>
std::function<AttributeReading()> value_of(const DeviceParts& d, Value value) {
  return [&d, value] {
    AttributeReading out = reading(d);
    out.value = value();
    return out;
  };
}
// A setting's row: its value is its set value.
template <class Value>
std::function<AttributeReading()> setting_of(const DeviceParts& d, Value value) {
  return [&d, value] {
    AttributeReading out = reading(d);
    out.value = value();
    out.w_value = out.value;
    return out;
  };
}
// A write run with the device mutex held.
template <class Write>
std::function<Status(const Json&)> locked(DeviceParts& d, Write write) {
  return [&d, write](const Json& value) -> Status {
    std::lock_guard lock(d.mutex);
    return write(value);
  };
}

}  // namespace hexapod::dev
