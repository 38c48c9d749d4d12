#include "hexapod/devices/stored_positions.hpp"

#include <algorithm>
#include <cctype>

namespace hexapod::dev {

namespace {
constexpr const char* kSavePositionUsage =
    "SavePosition takes a name, or {\"name\": ..., \"pose\": {axis: value}} (mm, deg, user frame; the axes left "
    "out from the set point); at the console: save NAME [AXIS=VALUE...]";
}  // namespace

Status check_position_name(const std::string& name) {
  const bool fits = !name.empty() && name.size() <= 64 &&
                    std::all_of(name.begin(), name.end(), [](unsigned char c) {
                      return std::isalnum(c) != 0 || c == '_' || c == '-' || c == '.';
                    });
  if (fits) return ok_status();
  return Error{reason::kInvalidValue, "a position's name is 1 to 64 letters, digits, '_', '-' or '.', got '" + name + "'"};
}

Result<SavePositionRequest> save_position_request(const Json& argument) {
  SavePositionRequest request;
  Json name = argument;
  if (argument.is_object()) {
    for (const auto& [key, value] : argument.items()) {
      if (key != "name" && key != "pose")
        return Error{reason::kInvalidValue, "'" + key + "' is not a SavePosition field (name, pose): " + kSavePositionUsage};
    }
    name = argument.value("name", Json());
    if (argument.contains("pose")) {
      request.pose = argument["pose"];
      if (!request.pose.is_object() && !request.pose.is_array())
        return Error{reason::kInvalidValue, "pose is {axis: value} or 6 numbers (mm, deg), got " +
                                                request.pose.dump() + ": " + kSavePositionUsage};
    }
  }
  if (!name.is_string()) return Error{reason::kInvalidValue, std::string(kSavePositionUsage) + ", got " + argument.dump()};
  request.name = name.get<std::string>();
  if (const Status good = check_position_name(request.name); !good) return good.error();
  return request;
}

}  // namespace hexapod::dev
