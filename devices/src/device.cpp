#include "hexapod/devices/device.hpp"

#include "hexapod/devices/registry.hpp"

#include <chrono>

namespace hexapod::dev {

double wall_clock_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}


const char* to_string(DevState s) {
  switch (s) {
    case DevState::ON: return "ON";
    case DevState::OFF: return "OFF";
    case DevState::MOVING: return "MOVING";
    case DevState::STANDBY: return "STANDBY";
    case DevState::FAULT: return "FAULT";
    case DevState::ALARM: return "ALARM";
    case DevState::INIT: return "INIT";
    case DevState::DISABLE: return "DISABLE";
    case DevState::UNKNOWN: return "UNKNOWN";
  }
  return "UNKNOWN";
}

const char* to_string(Quality q) {
  switch (q) {
    case Quality::VALID: return "VALID";
    case Quality::INVALID: return "INVALID";
    case Quality::ALARM: return "ALARM";
    case Quality::WARNING: return "WARNING";
    case Quality::CHANGING: return "CHANGING";
  }
  return "INVALID";
}

namespace {
void put_optional(Json& j, const char* key, const std::optional<double>& v) {
  j[key] = v ? Json(*v) : Json(nullptr);
}
}  // namespace

Json AttributeInfo::to_json() const {
  Json j = {{"name", name},     {"type", type},     {"writable", writable},
            {"unit", unit},     {"format", format}, {"description", description}};
  put_optional(j, "min_value", min_value);
  put_optional(j, "max_value", max_value);
  put_optional(j, "min_warning", min_warning);
  put_optional(j, "max_warning", max_warning);
  put_optional(j, "min_alarm", min_alarm);
  put_optional(j, "max_alarm", max_alarm);
  put_optional(j, "abs_change", abs_change);
  if (machine_min_value || machine_max_value) {
    put_optional(j, "machine_min_value", machine_min_value);
    put_optional(j, "machine_max_value", machine_max_value);
  }
  j["persisted"] = persisted;
  return j;
}

const char* to_string(ArgType type) {
  switch (type) {
    case ArgType::Void: return "void";
    case ArgType::AxisValues: return "axis_values";
    case ArgType::Doubles: return "doubles";
    case ArgType::Object: return "object";
    case ArgType::NameAndAxisValues: return "name_and_axis_values";
  }
  return "void";
}

const char* to_string(ResultType type) {
  switch (type) {
    case ResultType::Text: return "text";
    case ResultType::Object: return "object";
    case ResultType::Reasons: return "reasons";
  }
  return "text";
}

Json CommandInfo::to_json() const {
  Json j = {{"name", name},   {"in_type", in_type}, {"out_type", out_type}, {"description", description},
            {"moves", moves}, {"stops", stops},     {"arg", to_string(arg)},  {"result", to_string(result)}};
  if (arg == ArgType::Doubles) j["arg_count"] = arg_count;
  if (!verb.empty()) j["verb"] = verb;
  return j;
}

CommandInfo CommandInfo::from_json(const Json& j) {
  CommandInfo info;
  if (!j.is_object()) return info;
  info.name = j.value("name", "");
  info.in_type = j.value("in_type", "");
  info.out_type = j.value("out_type", "");
  info.description = j.value("description", "");
  info.moves = j.value("moves", false);
  info.stops = j.value("stops", false);
  const std::string arg = j.value("arg", "void");
  for (ArgType type : {ArgType::Void, ArgType::AxisValues, ArgType::Doubles, ArgType::Object, ArgType::NameAndAxisValues})
    if (arg == to_string(type)) info.arg = type;
  info.arg_count = j.value("arg_count", 0);
  const std::string result = j.value("result", "text");
  for (ResultType type : {ResultType::Text, ResultType::Object, ResultType::Reasons})
    if (result == to_string(type)) info.result = type;
  info.verb = j.value("verb", "");
  return info;
}

Json AttributeReading::to_json() const {
  return {{"value", value}, {"w_value", w_value}, {"quality", to_string(quality)}, {"time", time}};
}

void Registry::add(std::shared_ptr<Device> device) { devices_.push_back(std::move(device)); }

Result<std::shared_ptr<Device>> Registry::find(const std::string& name) const {
  if (name.empty()) {
    if (devices_.size() == 1) return devices_.front();
    return Error{reason::kUnknownDevice, "this daemon hosts " + std::to_string(devices_.size()) +
                                             " devices: name one with \"device\""};
  }
  for (const auto& d : devices_)
    if (d->name() == name) return d;
  std::string names;
  for (const auto& d : devices_) names += (names.empty() ? "" : ", ") + d->name();
  return Error{reason::kUnknownDevice, "no device named '" + name + "' (hosted: " + names + ")"};
}

}  // namespace hexapod::dev
