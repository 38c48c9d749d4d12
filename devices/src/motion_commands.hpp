#pragma once
// The hexapod device's commands that move the platform: MoveTo and MoveRelative (and
// every axis write), GotoPosition, MoveLegs, Trajectory, Home, and CheckMove, which
// answers what MoveTo would do. Each checks the whole request before anything moves.
// Called with the device mutex held.
#include <optional>
#include <string>

#include "command_args.hpp"

namespace hexapod::dev {

struct DeviceParts;

// Why motion may not start now (the state, homing, the estimate), or nothing.
std::optional<Error> motion_refusal(const DeviceParts& d, bool allow_unhomed = false);

// A straight-line move of the platform to `target` (about the pivot), checked whole.
Result<Json> move_to(DeviceParts& d, const Pose& target);
// MoveTo and MoveRelative: `argument` as axis_request takes it.
Result<Json> move_axes(DeviceParts& d, const Json& argument, bool relative);
Result<Json> check_move(const DeviceParts& d, const Json& argument);
Result<Json> goto_position(DeviceParts& d, const Json& argument);
Result<Json> move_legs(DeviceParts& d, const Json& argument);
Result<Json> start_trajectory(DeviceParts& d, const Json& argument);
Result<Json> start_homing(DeviceParts& d);

}  // namespace hexapod::dev
