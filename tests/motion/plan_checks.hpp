#pragma once
// Independent checks of a MovePlan: sample it densely in time, run the kinematics
// library's own inverse and forward kinematics on what comes out, and compare with
// the limits and the tolerance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/motion/planner.hpp"
#include "test_support.hpp"

namespace hexapod::motion::test {

using hexapod::test::m3;

struct DenseResult {
  double max_speed = 0;         // mm/s, any leg, of the ideal legs along the reference
  double max_acceleration = 0;  // mm/s^2
  double max_jerk = 0;          // mm/s^3
  double max_command_speed = 0; // mm/s, of the cam's interpolated leg commands
  double translation_error = 0; // mm: FK(leg commands) against the reference pose
  double rotation_error = 0;    // rad
  double max_step_error = 0;    // microsteps: motor command against exact IK (base removed)
};

// `samples` time steps over the move (after the take-up); forward kinematics on every
// `fk_every`-th sample.
inline DenseResult dense_check(const config::HexapodConfig& config, const MovePlan& plan, int samples,
                               int fk_every = 7) {
  DenseResult out;
  const kin::Geometry& g = config.geometry;
  const double t0 = plan.take_up.duration_s, T = plan.duration_s - t0;
  if (T <= 0) return out;
  const double dt = T / samples;
  std::vector<kin::LegVector> legs(samples + 1), command(samples + 1);
  std::vector<MoveSample> taken(samples + 1);
  for (int k = 0; k <= samples; ++k) {
    taken[k] = sample(plan, t0 + k * dt);
    legs[k] = kin::leg_deltas(g, taken[k].reference_pose, plan.pivot);
    command[k] = taken[k].leg_command_mm;
  }
  const int sa = std::max(1, int(std::ceil(5e-4 / dt)));
  const int sj = std::max(1, int(std::ceil(2e-3 / dt)));
  // The drive's offset between motor steps and legs, as move_plan.hpp defines it: the
  // motor at the start minus the start leg rounded to steps, plus the take-up.
  kin::LegVector base;
  for (int i = 0; i < 6; ++i) {
    base[i] = double(plan.legs[i].start_steps + plan.take_up.steps[i]) -
              std::round(plan.legs[i].start_mm * plan.steps_per_mm);
  }
  for (int k = 0; k <= samples; ++k) {
    for (int i = 0; i < 6; ++i) {
      const double exact = base[i] + legs[k][i] * plan.steps_per_mm;
      out.max_step_error = std::max(out.max_step_error, std::abs(taken[k].motor_steps[i] - exact));
    }
    if (k >= 1) {
      out.max_speed = std::max(out.max_speed, ((legs[k] - legs[k - 1]) / dt).cwiseAbs().maxCoeff());
      out.max_command_speed = std::max(out.max_command_speed, ((command[k] - command[k - 1]) / dt).cwiseAbs().maxCoeff());
    }
    // Higher differences over wider steps: leg lengths carry ~1e-13 mm of rounding,
    // which a third difference at 0.1 ms would amplify to mm/s^3. Both stencils have
    // non-negative kernels, so they never overshoot the true maximum.
    if (k >= sa && k + sa <= samples) {
      const double h = sa * dt;
      const kin::LegVector a = (legs[k + sa] - 2 * legs[k] + legs[k - sa]) / (h * h);
      out.max_acceleration = std::max(out.max_acceleration, a.cwiseAbs().maxCoeff());
    }
    if (k >= sj && k + 2 * sj <= samples) {
      const double h = sj * dt;
      const kin::LegVector j = (legs[k + 2 * sj] - 3 * legs[k + sj] + 3 * legs[k] - legs[k - sj]) / (h * h * h);
      out.max_jerk = std::max(out.max_jerk, j.cwiseAbs().maxCoeff());
    }
    if (k % fk_every == 0) {
      kin::ForwardOptions options;
      options.tolerance = 1e-12;
      const kin::ForwardResult fk =
          kin::forward_from_deltas(g, command[k], taken[k].reference_pose, plan.pivot, options);
      EXPECT_TRUE(fk.ok()) << "forward kinematics at t=" << t0 + k * dt;
      const kin::PoseVector e = fk.pose.vector() - taken[k].reference_pose.vector();
      out.translation_error = std::max(out.translation_error, e.head<3>().cwiseAbs().maxCoeff());
      out.rotation_error = std::max(out.rotation_error, e.tail<3>().cwiseAbs().maxCoeff());
    }
  }
  return out;
}

// Everything a valid plan must satisfy.
inline void expect_valid_plan(const config::HexapodConfig& config, const MovePlan& plan, const PlanRequest& request,
                              int samples = 6000) {
  const DenseResult d = dense_check(config, plan, samples);
  const double speed = request.max_leg_speed.value_or(config.legs.max_speed);
  const double accel = request.max_leg_acceleration.value_or(config.legs.max_acceleration);
  const double jerk = request.max_leg_jerk.value_or(config.legs.max_jerk);
  // Finite differences average; they can only underestimate a maximum, except for
  // rounding in the differences (below 1e-6 relative at these steps).
  EXPECT_LE(d.max_speed, speed * (1 + 1e-6));
  EXPECT_LE(d.max_command_speed, speed * (1 + 1e-6));
  EXPECT_LE(d.max_acceleration, accel * (1 + 1e-5));
  if (plan.profile == ProfileKind::s_curve) {
    EXPECT_LE(d.max_jerk, jerk * (1 + 1e-3));
  }
  EXPECT_LE(d.translation_error, request.tolerance.translation_mm);
  EXPECT_LE(d.rotation_error, request.tolerance.rotation_rad);
  // Commands within rounding (half a step) plus interpolation (well below a step) of exact.
  EXPECT_LE(d.max_step_error,
            plan.max_rounding_steps + plan.interpolation_leg_error_mm * plan.steps_per_mm * (1 + 1e-3) + 1e-3);
  EXPECT_LE(plan.interpolation_deviation.translation_mm, request.tolerance.translation_mm);
  EXPECT_LE(plan.interpolation_deviation.rotation_rad, request.tolerance.rotation_rad);

  // End positions exact to one count: against the library's inverse kinematics.
  const kin::LegVector end = kin::leg_deltas(config.geometry, plan.to, plan.pivot);
  const kin::LegVector start = kin::leg_deltas(config.geometry, plan.from, plan.pivot);
  for (int i = 0; i < 6; ++i) {
    const LegMotion& leg = plan.legs[i];
    EXPECT_LE(std::abs(leg.end_counts - end[i] * plan.counts_per_mm), 0.5 + 1e-6) << "leg " << i + 1;
    const double motor_travel_counts =
        double(leg.end_steps - leg.start_steps - plan.take_up.steps[i]) / plan.steps_per_mm * plan.counts_per_mm;
    EXPECT_LE(std::abs(motor_travel_counts - (end[i] - start[i]) * plan.counts_per_mm), 1.0) << "leg " << i + 1;
    const MoveSample last = sample(plan, plan.duration_s);
    EXPECT_EQ(last.motor_steps[i], double(leg.end_steps)) << "leg " << i + 1;
  }
  const MoveSample last = sample(plan, plan.duration_s);
  EXPECT_TRUE(last.finished);
  EXPECT_EQ(last.reference_pose, plan.to);
  EXPECT_GE(plan.duration_s, plan.lower_bound_s * (1 - 1e-9));
  EXPECT_GE(plan.limiting_leg, 0);
  EXPECT_LE(plan.limiting_leg, 5);
}

}  // namespace hexapod::motion::test
