#pragma once
// The supervisor's threshold checks (the thesis' t1 on the pose, t2 on the legs) and the
// texts that name a deviation, as pure functions: the dynamic check of a running move
// against its reference and its straight line, the static check at its end.
#include <optional>
#include <string>
#include <utility>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::dev::checks {

using kin::LegVector;

// The largest |leg error| (mm).
double leg_worst(const LegVector& error);
// The largest |error| / threshold over the six axes, and which axis it is.
std::pair<double, int> pose_ratio(const kin::PoseVector& error, const kin::PoseVector& threshold);
// The largest |deviation| / threshold of `pose` from the segment from -> to, and the
// axis where it is largest: the nearest point of the segment, with each axis scaled by
// its threshold so that mm and rad weigh alike.
std::pair<double, int> off_segment(const kin::Pose& from, const kin::Pose& to, const kin::Pose& pose,
                                   const kin::PoseVector& threshold);

// What failed when a running move leaves its dynamic thresholds.
struct DynamicViolation {
  std::string what;       // "leg 2 error 23.10 um is beyond the dynamic threshold 22.00 um", ...
  int worst_leg = 0;      // 0-based, the leg with the largest error
  bool off_line = false;  // the platform left the move's straight line beyond the threshold
};
// The dynamic check: each leg against t2, the pose against t1, and the pose against
// the straight line (`off_line`: as off_segment gives it); nothing when all pass.
std::optional<DynamicViolation> dynamic_violation(const LegVector& leg_error, const kin::PoseVector& pose_error,
                                                  std::pair<double, int> off_line, const config::Thresholds& dynamic);
// The static check allows one encoder count of quantisation on top of t2 (t2 is one
// count on the M3): the largest leg error (mm) that passes.
double static_leg_allowance(const config::Thresholds& thresholds, const config::LegDrive& legs);

// "(1.0000, 0.0000, 2.5000 mm, 0.000000, 0.000000, 0.000000 deg)"
std::string pose_text(const kin::Pose& pose);
// "z error 3.1 um" / "psi error 12.7 urad": an axis' error with its name.
std::string axis_error_text(int axis, double error);
// "z 3.1 um" / "psi 12.7 urad": an axis' deviation in the units a person reads.
std::string deviation_text(int axis, double value);

}  // namespace hexapod::dev::checks
