#pragma once
// Stored positions (docs/frames.md, "Stored positions"): what SavePosition takes and
// what a position's name may be. A plain part, called by the hexapod device.
#include <string>

#include "hexapod/devices/device.hpp"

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

}  // namespace hexapod::dev
