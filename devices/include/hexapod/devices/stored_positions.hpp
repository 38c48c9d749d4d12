#pragma once
// Stored positions (docs/frames.md, "Stored positions"): what SavePosition takes and
// what a position's name may be. A plain part, called by the hexapod device.
#include <cstddef>
#include <map>
#include <string>

#include "hexapod/devices/device.hpp"
#include "hexapod/kinematics/frames.hpp"

namespace hexapod::dev {

// A stored position's name: what a person types after `goto`; 1 to 64 letters,
// digits, '_', '-' or '.'.
Status check_position_name(const std::string& name);

// SavePosition's argument, as given: "name", {"name": "name"} or {"name": "name",
// "pose": {axis: value} or [x, y, z, theta, phi, psi]} (mm, deg, user frame).
struct SavePositionRequest {
  std::string name;
  Json pose;  // null: the set point; else the axes as given (checked as a move's by the device)
};
// Refuses anything else naming it: a field other than name and pose (the axes belong
// in pose), a name that is not one, a pose that is neither form.
Result<SavePositionRequest> save_position_request(const Json& argument);

// A stored position: the axes as they read when it was saved, and the frames they were
// read in (a position saved in other frames goes to the same place of the platform).
struct StoredPosition {
  kin::Pose axes;      // user frame, mm and rad, on the readings' grid
  kin::Frames frames;  // the user and object frames then
  double time = 0;     // s since the Unix epoch
};

// The stored positions, by name; as the `positions` attribute and the properties file
// hold them: {name: {pose, user_frame, object_frame, time}} (mm, deg).
class StoredPositions {
 public:
  static constexpr std::size_t kMaxPositions = 256;

  // Refuses anything but that form, naming the position.
  static Result<StoredPositions> from_json(const Json& saved);
  Json json() const;
  Json json(const StoredPosition& position) const;

  const StoredPosition* find(const std::string& name) const;
  // "a, b, c", or "none".
  std::string names() const;
  // Stores or replaces `name`; refuses a new one beyond kMaxPositions.
  Status store(const std::string& name, const StoredPosition& position);
  bool erase(const std::string& name) { return positions_.erase(name) > 0; }

 private:
  std::map<std::string, StoredPosition> positions_;
};

}  // namespace hexapod::dev
