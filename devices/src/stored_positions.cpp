#include "hexapod/devices/stored_positions.hpp"

#include <algorithm>
#include <cctype>

#include "device_values.hpp"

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

Result<StoredPositions> StoredPositions::from_json(const Json& saved) {
  if (!saved.is_object()) return Error{reason::kInvalidValue, "positions is an object, got " + saved.dump()};
  StoredPositions out;
  for (const auto& [name, stored] : saved.items()) {
    if (const Status good = check_position_name(name); !good) return good.error();
    auto refused = [&name] {
      return Error{reason::kInvalidValue, "position '" + name + "' is not {pose, user_frame, object_frame}"};
    };
    if (!stored.is_object() || !stored.contains("pose")) return refused();
    const auto axes = frame_from("pose", stored["pose"]);
    const auto user = frame_from("user_frame", stored.value("user_frame", Json()));
    const auto object = frame_from("object_frame", stored.value("object_frame", Json()));
    if (!axes || !user || !object) return refused();
    const Json time = stored.value("time", Json(0.0));
    out.positions_[name] = {axes.value(), {user.value(), object.value()}, time.is_number() ? time.get<double>() : 0.0};
  }
  return out;
}

Json StoredPositions::json(const StoredPosition& p) const {
  return {{"pose", frame_json(p.axes)},
          {"user_frame", frame_json(p.frames.user)},
          {"object_frame", frame_json(p.frames.object)},
          {"time", p.time}};
}

Json StoredPositions::json() const {
  Json out = Json::object();
  for (const auto& [name, p] : positions_) out[name] = json(p);
  return out;
}

const StoredPosition* StoredPositions::find(const std::string& name) const {
  const auto it = positions_.find(name);
  return it == positions_.end() ? nullptr : &it->second;
}

std::string StoredPositions::names() const {
  std::string names;
  for (const auto& [known, stored] : positions_) names += (names.empty() ? "" : ", ") + known;
  return names.empty() ? "none" : names;
}

Status StoredPositions::store(const std::string& name, const StoredPosition& position) {
  if (!positions_.count(name) && positions_.size() >= kMaxPositions)
    return Error{reason::kNotAllowed, "256 positions are stored already: DeletePosition one first"};
  positions_[name] = position;
  return ok_status();
}

}  // namespace hexapod::dev
