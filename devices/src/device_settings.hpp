#pragma once
// The hexapod device's settings, each changed at rest and kept in the properties file:
// the frames and the pivot (docs/frames.md), the user limits, the leg speed and
// acceleration limits, the stored positions; AdoptPosition and Reach, which answer from
// the set point. Called with the device mutex held.
#include <string>

#include "command_args.hpp"

namespace hexapod::dev {

struct DeviceParts;

// The persisted attributes' set values (values, for read-only ones), by their keys.
Json properties(const DeviceParts& d);
// Saves the properties; a failure is logged and returned, naming the file.
Status persist(DeviceParts& d);
// Restores what the file holds, each value checked against the configuration: a bad
// value is named and left at the configuration's, the others still restored.
void restore_properties(DeviceParts& d);

// New frames, at rest: the platform stays where it is (its set point and estimate are
// the same place, about the new pivot), which must stay reachable; then saved.
Status change_frames(DeviceParts& d, const kin::Frames& next, const std::string& what);
Status write_frame(DeviceParts& d, bool user, const Json& value);
Result<Json> set_pivot(DeviceParts& d, const Json& argument);
Status write_user_limits(DeviceParts& d, const Json& value);
// The velocity (`is_speed`) or acceleration limit: its range, a write, a restore.
LegLimitRange leg_limit_range(const DeviceParts& d, bool is_speed);
Status write_leg_limit(DeviceParts& d, bool is_speed, const Json& value);

Result<Json> save_position(DeviceParts& d, const Json& argument);
Result<Json> delete_position(DeviceParts& d, const Json& argument);
Result<Json> adopt_position(DeviceParts& d);
Result<Json> reach(const DeviceParts& d, const Json& argument);

}  // namespace hexapod::dev
