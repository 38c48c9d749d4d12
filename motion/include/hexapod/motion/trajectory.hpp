#pragma once
// plan_trajectory: one continuous motion through a list of poses, from rest at the
// first to rest at the last without stopping between, planned against the legs' speed
// and acceleration limits, validated along the whole path before anything moves, and
// executed as leg PVT segments (a MovePlan in pvt mode, sampled like any other).
//
// The path is a piecewise cubic in pose space (x, y, z, theta, phi, psi against time)
// through the points, its knots at the times the points are passed, with zero velocity
// at both ends and a continuous velocity. By default it is shape-preserving: between
// two consecutive points no coordinate leaves the interval their values span (a mirror
// near an aperture does not swing past the points it was given). A caller may allow an
// overshoot for a smoother path (TrajectoryShape). The legs follow it by exact inverse
// kinematics.
#include <optional>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/pose.hpp"
#include "hexapod/motion/planner.hpp"

namespace hexapod::motion {

// How fast the trajectory runs: exactly one of the two.
struct TrajectoryTiming {
  // mm/s: the platform's largest translational speed (|d(x, y, z)/dt|) along the path.
  // The points are spaced in time by their distance (a segment that hardly translates
  // by the time its legs need at their speed limit), then the whole timing is scaled
  // until the speed is reached or a leg's speed or acceleration limit holds it lower.
  std::optional<double> speed_mm_s;
  // s from the start (the take-up excluded) at which each point is passed: one per
  // point, increasing, the first 0. Rounded to the controller's 1/1024 s sample clock.
  // Refused, with the leg, the quantity, its value, the limit and the time, when a leg
  // would exceed its limits.
  std::vector<double> times_s;
};

// How far the path may pass beyond the points between them.
struct TrajectoryShape {
  // How far a coordinate may pass beyond the interval of the two consecutive points
  // around it: mm for x, y, z; rad for theta, phi, psi. 0 (the default): never (the
  // monotone piecewise cubic: zero velocity in a coordinate at a point where it turns
  // round). Above 0: the C2 spline's velocities where they stay within, blended toward
  // the monotone ones where they would not. Infinity: the C2 spline through the points.
  double overshoot_mm = 0;
  double overshoot_rad = 0;
};

// `points` in mm and rad about the pivot; points[0] is where the platform is now.
// The request must be in pvt mode with a trapezoid profile (a trajectory limits leg
// speed and acceleration, not jerk) and no max_path_speed. Every refusal is a reason
// with its point (Reason::point) or its time (Reason::time_s) in the text: "point 2:
// ...", "between points 2 and 3 at t=1.234 s: ...". Never throws.
PlanResult plan_trajectory(const config::HexapodConfig& config, const std::vector<kin::Pose>& points,
                           const TrajectoryTiming& timing, const PlanRequest& request,
                           const TrajectoryShape& shape = {});

}  // namespace hexapod::motion
