#pragma once
// The axes' ranges and bands in the user frame. The machine's ranges are a box on the
// platform pose about the pivot (pivot displacement d, angles of R_MP); the axes are the
// pose of O in U (frames.hpp): translation R_U^T (d + c - u), rotation R_U^T R_MP R_O, with
// c the pivot (O's origin) and u U's origin. An axis' range is a box in the user frame
// when the axis follows one machine axis alone, shifted and maybe mirrored: a translation
// when U's rotation turns it onto one machine axis (no rotation, or quarter turns), the
// angles when U turns about z only and O about x only. Any other axis has no range of
// its own (it depends on several machine axes at once): it is left without one, and the
// device's checks say what a value would break.
#include <array>
#include <optional>
#include <vector>

#include "hexapod/devices/device.hpp"
#include "hexapod/kinematics/frames.hpp"

namespace hexapod::dev {

// axis = scale * machine axis `source` + offset (internal units: mm, rad).
struct AxisMap {
  int source = 0;      // the machine axis (0-5: x, y, z, theta, phi, psi)
  double scale = 1;    // +1 or -1
  double offset = 0;   // mm or rad
};

// Per user axis, its map from one machine axis, or nullopt when it has none.
std::array<std::optional<AxisMap>, 6> user_axis_maps(const kin::Frames& frames);

// The six axes' infos (named x ... psi; ranges and bands in the machine's terms, mm and
// deg, as declared) with their ranges and bands in the user frame of `frames`: mapped,
// or unset where the axis has no map or its angle range would cross +-180 deg.
void ranges_in_user_frame(std::vector<AttributeInfo>& infos, const kin::Frames& frames);

}  // namespace hexapod::dev
