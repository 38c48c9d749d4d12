#pragma once
// Internal pieces of the planner, shared by its translation units.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/motion/move_plan.hpp"
#include "hexapod/motion/path.hpp"
#include "hexapod/motion/planner.hpp"
#include "hexapod/motion/profile.hpp"

namespace hexapod::motion::detail {

struct LegLimits {
  double speed = 0;         // mm/s
  double acceleration = 0;  // mm/s^2
  double jerk = 0;          // mm/s^3
};

// A stretch [s0, s1] of the path with its own parameter sigma in [0, 1]
// (s = s0 + sigma (s1 - s0)); derivatives below are with respect to sigma.
struct PathGrid {
  double s0 = 0, s1 = 1;
  std::vector<double> s;                // global path parameter of each point
  std::vector<LegDerivatives> legs;     // derivatives with respect to sigma
  int intervals() const { return int(s.size()) - 1; }
};
PathGrid sample_grid(const StraightLinePath& path, double s0, double s1, int intervals);
LegDerivatives derivatives_on(const StraightLinePath& path, double s0, double s1, double sigma);

// The path parameter's own limits (sigma units): what the master must respect.
struct SigmaLimits {
  double velocity = 0;      // 1/s
  double acceleration = 0;  // 1/s^2
  double deceleration = 0;  // 1/s^2
  double jerk = 0;          // 1/s^3 (S-curve)
};

// The fastest sigma limits under which every leg stays within `limits`, from the
// sampled derivatives with their between-sample variation bounded.
SigmaLimits scale_to_legs(const PathGrid& grid, ProfileKind kind, const LegLimits& limits);

struct LimitCheck {
  double ratio = 0;          // largest (leg value / leg limit) over legs and quantities
  int leg = -1;              // where it happens
  std::string quantity;      // "speed", "acceleration", "jerk"
  double speed_ratio = 0, acceleration_ratio = 0, jerk_ratio = 0;
  std::array<double, kin::kLegs> max_speed{}, max_acceleration{}, max_jerk{};
};

// Samples the legs along `sigma_profile` (sigma against time) densely in time,
// phase boundaries included on both sides.
LimitCheck check_limits(const StraightLinePath& path, double s0, double s1, const Profile& sigma_profile,
                        const LegLimits& limits, int samples);

// Pose error (interpolated legs against exact) by forward kinematics seeded at the
// exact pose: the largest translation (mm) and rotation (rad) error components.
PoseDeviation pose_error(const kin::Geometry& geometry, const StraightLinePath& path, double s,
                         const kin::LegVector& legs_mm);

// The pose error that small leg errors (mm) cause at pose(s), to first order: J^-1 dl,
// i.e. one Newton step of forward kinematics seeded at the exact pose.
class LinearizedPose {
 public:
  LinearizedPose() = default;
  LinearizedPose(const kin::Geometry& geometry, const StraightLinePath& path, double s);
  PoseDeviation of(const kin::LegVector& leg_error_mm) const;

 private:
  Eigen::PartialPivLU<kin::Jacobian> lu_;
};

PoseDeviation linear_pose_error(const kin::Geometry& geometry, const StraightLinePath& path, double s,
                                const kin::LegVector& leg_error_mm);

std::int64_t round_to_int(double value);
int sign_of(double value, double dead_band);

// A number for a message: six significant digits.
std::string number(double v);

// Galil's SP and AC rounded down to what the controller takes.
inline std::int64_t floor_to(double value, std::int64_t resolution, std::int64_t minimum, std::int64_t maximum) {
  if (!(value > 0)) return minimum;
  const double steps = std::floor(value / double(resolution));
  const double clamped = std::clamp(steps * double(resolution), double(minimum), double(maximum));
  return std::int64_t(clamped);
}

inline constexpr int kGridIntervals = 256;        // path samples for scaling and the segment estimate

inline constexpr int kLimitSamples = 512;         // time samples when checking leg limits
inline constexpr double kLimitMargin = 1 - 1e-6;  // plan this close to the limits, no closer

// Shrinks the sigma limits until the legs' sampled maxima stay inside their limits.
// `build` turns sigma limits into the profile that will run (rounding included).
template <typename Build>
LimitCheck fit_to_limits(const StraightLinePath& path, double s0, double s1, SigmaLimits& sl,
                         const LegLimits& limits, Build build) {
  LimitCheck check;
  for (int iteration = 0; iteration < 12; ++iteration) {
    const Profile sigma = build(sl);
    check = check_limits(path, s0, s1, sigma, limits, kLimitSamples);
    if (check.ratio <= kLimitMargin) return check;
    // What the built profile really uses, then cut the offending limit by its excess;
    // after a few rounds, slow the whole shape down instead.
    SigmaLimits used{sigma.peak_velocity(), sigma.peak_acceleration(), sigma.peak_deceleration(),
                     sigma.peak_jerk()};
    if (used.jerk == 0) used.jerk = sl.jerk;
    if (iteration < 4) {
      if (check.speed_ratio > kLimitMargin) used.velocity *= kLimitMargin / check.speed_ratio;
      if (check.acceleration_ratio > kLimitMargin) {
        used.acceleration *= kLimitMargin / check.acceleration_ratio;
        used.deceleration *= kLimitMargin / check.acceleration_ratio;
      }
      if (check.jerk_ratio > kLimitMargin) used.jerk *= kLimitMargin / check.jerk_ratio;
    } else {
      const double k = std::max({check.speed_ratio, std::sqrt(check.acceleration_ratio), std::cbrt(check.jerk_ratio)}) /
                       kLimitMargin;
      used.velocity /= k;
      used.acceleration /= k * k;
      used.deceleration /= k * k;
      used.jerk /= k * k * k;
    }
    sl = used;
  }
  return check;
}

inline LegLimits with_margin(const LegLimits& l) {
  return LegLimits{l.speed * kLimitMargin, l.acceleration * kLimitMargin, l.jerk * kLimitMargin};
}

struct PvtBuildResult {
  bool ok = false;
  std::string error;           // why not, when !ok
  double deviation_ratio = 0;  // deviation / tolerance reached
  double rounding_steps = 0;   // bound on |commanded - exact| motor position, microsteps
  PoseDeviation knot_rounding;         // pose effect of rounding the knots' positions
  double velocity_rounding_steps = 0;  // bound on what rounded velocities add between knots, microsteps
};

// Fills plan.pvt (and the plan's duration, segments, deviation, limiting leg).
PvtBuildResult build_pvt_move(const kin::Geometry& geometry, const StraightLinePath& path, ProfileKind kind,
                              const SigmaLimits& sigma_limits, const LegLimits& limits, const Tolerance& tolerance,
                              const LegSteps& motor_base, MovePlan& plan);

// ECAM (ecam_fit.cpp): fills plan.cam_moves, the tables with as few segments as meet
// the tolerance and each stretch's master as fast as the legs' limits and the
// controller's ranges allow, and the plan's duration, segments, deviations and
// limiting leg. Anything else than ok comes with its reasons appended.
PlanStatus build_ecam_move(const kin::Geometry& geometry, const StraightLinePath& path, const PathGrid& grid,
                           const PlanRequest& request, const LegLimits& limits, const LegLimits& planned,
                           const LegSteps& motor_base, MovePlan& plan, std::vector<Reason>& reasons);

}  // namespace hexapod::motion::detail
