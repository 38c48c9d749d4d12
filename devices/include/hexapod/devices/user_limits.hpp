#pragma once
// Limits of the user's own on the six axes, in the user frame (docs/frames.md, "User
// limits"): the checks of a value written to `user_limits`, and how far a pose is
// outside them. A plain part, called by the hexapod device under its mutex.
//
// The platform may stand outside the limits without having moved there: limits loaded
// at start-up from the properties file, a platform homed or moved by another program.
// It must be able to come back, so every check takes how far each axis was outside
// before (`allowed`): such an axis may stay as far outside or come closer, on the same
// side; an axis inside may not leave. A write of the limits or the frames never puts the platform
// farther outside than it was.
#include <array>
#include <optional>
#include <vector>

#include "hexapod/devices/device.hpp"
#include "hexapod/kinematics/workspace.hpp"

namespace hexapod::dev {

using AxisValues = std::array<double, 6>;  // x, y, z mm, theta, phi, psi deg (user frame)

struct AxisLimit {
  double min = 0;  // mm or deg
  double max = 0;  // mm or deg
};

class UserLimits {
 public:
  // {axis: [min, max]} (mm, deg), min < max, finite; {} for none. Refused naming what is wrong.
  static Result<UserLimits> from_json(const Json& value);

  const Json& json() const { return json_; }
  const std::optional<AxisLimit>& axis(int a) const { return axes_[a]; }

  // How far each axis of `axes` is outside its limit (mm, deg): positive above the
  // maximum, negative below the minimum, 0 inside or without a limit. A value typed
  // equal to a limit that comes back from the frames' conversion 1e-15 off is on it.
  AxisValues excess(const AxisValues& axes) const;

  // The limits `axes` breaks, each in words. An axis `allowed[a]` outside already (as
  // excess gives it) may stay as far outside on that side or come closer; it may not
  // go farther, nor leave the limits on the other side. `machine` names the machine's
  // range (mm, rad).
  std::vector<kin::Reason> reasons(const AxisValues& axes, const AxisValues& allowed,
                                   const kin::WorkspaceLimits& machine) const;
  // The same, nothing outside allowed.
  std::vector<kin::Reason> reasons(const AxisValues& axes, const kin::WorkspaceLimits& machine) const {
    return reasons(axes, AxisValues{}, machine);
  }

 private:
  Json json_ = Json::object();
  std::array<std::optional<AxisLimit>, 6> axes_{};
};

// The reasons joined into one sentence ("; " between them).
std::string join_reasons(const std::vector<kin::Reason>& reasons);

}  // namespace hexapod::dev
