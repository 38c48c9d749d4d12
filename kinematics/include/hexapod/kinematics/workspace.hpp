#pragma once
// Move validation: is a pose reachable, and if not, every reason why, each naming
// the leg or axis, the value and the limit.
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::kin {

struct AxisRange {
  double min = 0.0;  // mm or rad
  double max = 0.0;  // mm or rad
};

struct WorkspaceLimits {
  std::array<AxisRange, 6> axes;          // per axis x..psi, mm and rad
  double max_condition_number = 1e3;      // bound on normalized_condition_number
};

enum class Violation {
  not_finite,    // a pose coordinate is NaN or infinite
  axis_range,    // a coordinate outside its axis range
  leg_stroke,    // a leg delta outside the stroke
  joint_angle,   // a leg beyond its joint's cone
  singularity,   // too close to a singular configuration
};
std::string_view to_string(Violation violation);

struct Reason {
  Violation violation;
  int index = -1;     // axis (0..5) or leg (0..5), -1 when neither
  double value = 0;   // the offending value, in the unit of `unit`
  double limit = 0;   // the bound it broke, same unit
  std::string unit;   // "mm", "deg", "" for the condition number
  std::string text;   // "leg 4 length change 52.1 mm is above the stroke maximum 47.5 mm"
};

struct PoseCheck {
  bool reachable = false;
  std::vector<Reason> reasons;  // empty when reachable
  LegVector leg_deltas = LegVector::Zero();  // mm, valid when the pose is finite
  double condition_number = 0;               // normalized, valid when finite
};

PoseCheck check_pose(const Geometry& geometry, const WorkspaceLimits& limits, const Pose& pose,
                     const Vec3& pivot = Vec3::Zero());

}  // namespace hexapod::kin
