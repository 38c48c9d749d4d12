#pragma once
// Values as the protocol carries them: mm and degrees outside, mm and radians inside;
// the decimal grids readings are reported on; numbers and frames from JSON. Pure
// functions, shared by the hexapod device's parts.
#include <limits>
#include <optional>
#include <string>

#include "hexapod/devices/device.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/kinematics/frames.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::dev {

using kin::Pose;
using kin::PoseVector;

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Protocol units: mm and degrees; internal: mm and radians.
double to_protocol(int axis, double v);
double from_protocol(int axis, double v);
// An axis' protocol unit: "mm" for x, y, z, "deg" for theta, phi, psi.
const char* unit_of(int axis);

// `v` on the grid of 1/`per_unit` (an integer such as 10000): dividing by it, not
// multiplying by a step, gives the double nearest the decimal (753.9998, not
// 753.9997999999999; 0.02 stays 0.02), and no -0.
double on_grid(double v, double per_unit);
// The finest power of ten not finer than `step`, as its inverse (1e-4 -> 10000).
double decimal_grid(double step);

// 0-5 for x ... psi, -1 for anything else.
int axis_index(const std::string& name);

Error not_finite(const std::string& what, const Json& value);
// A number from a protocol value: JSON numbers only; NaN and infinities are none.
std::optional<double> finite_number(const Json& value);

Json legs_json(const LegVector& v, double scale = 1.0);

// A frame or pose as the user gives it: [x, y, z mm, theta, phi, psi deg], degrees back
// from radians on a 1e-9 grid, so that 30 reads 30, not 29.999999999999996.
Json frame_json(const Pose& frame);
// A frame as the protocol writes it: [x, y, z mm, theta, phi, psi deg], translations
// within 2000 mm and angles within 180 deg; `name` names it in a refusal.
Result<Pose> frame_from(const std::string& name, const Json& value);
// A rotation centre in the platform frame: [x, y, z] mm, each finite and within 2000 mm.
Result<kin::Vec3> pivot_from(const Json& value);
// The frames that make a pivot c (the rotation centre of earlier versions): U = O = (c, 0).
kin::Frames pivot_frames(const kin::Vec3& c);

}  // namespace hexapod::dev
