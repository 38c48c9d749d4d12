#pragma once
// The hexapod device's commands that move the platform: MoveTo and MoveRelative (and
// every axis write), GotoPosition, MoveLegs, Trajectory, Home, and CheckMove, which
// answers what MoveTo would do. Each checks the whole request before anything moves.
// Called with the device mutex held.
#include <optional>
#include <string>

#include "command_args.hpp"
#include "hexapod/devices/move_supervisor.hpp"
#include "set_point.hpp"

namespace hexapod::dev {

struct DeviceParts;

// Why motion may not start now (the state, homing, the estimate), or nothing.
std::optional<Error> motion_refusal(const DeviceParts& d, bool allow_unhomed = false);

// A straight-line move of the platform to `target` (about the pivot), checked whole.
Result<Json> move_to(DeviceParts& d, const Pose& target);
// The same, started now whatever the state says (the caller has judged it: a merge
// window's move as it closes).
Result<Json> start_move_now(DeviceParts& d, const Pose& target);
// A move's reply: its plan, the message and the targets in the user frame, and a
// warning when the change is below an axis' resolution.
Json move_reply(const DeviceParts& d, const MoveStart& start, const Pose& target);
// The supervisor's "moving to (pose) in T" with the pose as the axes in the user frame.
std::string in_user_frame(const SetPoint& place, const std::string& description, const Pose& target);
Result<Json> check_move(const DeviceParts& d, const Json& argument);
Result<Json> goto_position(DeviceParts& d, const Json& argument);
Result<Json> move_legs(DeviceParts& d, const Json& argument);
Result<Json> start_trajectory(DeviceParts& d, const Json& argument);
Result<Json> start_homing(DeviceParts& d);

}  // namespace hexapod::dev
