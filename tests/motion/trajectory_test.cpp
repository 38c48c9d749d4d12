// plan_trajectory: one motion through several points, rest to rest, within the legs'
// limits, validated between the points, as PVT. Every expectation is checked against
// the kinematics library (inverse and forward) and finite differences of sample().
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/motion/trajectory.hpp"
#include "plan_checks.hpp"
#include "trajectory_support.hpp"

namespace hexapod::motion {
namespace {

using test::m3;

constexpr double kRate = 1024.0;  // PVT samples per second, as the controller counts them

using test::at_speed;
using test::mm_deg;
using test::traj_request;

TrajectoryTiming at_times(std::vector<double> s) {
  TrajectoryTiming t;
  t.times_s = std::move(s);
  return t;
}

std::string reasons_of(const PlanResult& r) {
  std::string out;
  for (const Reason& reason : r.reasons) out += reason.text + "\n";
  return out;
}

// The refusal's kind, where it is, and the leg or axis it names.
void expect_reason(const Reason& reason, Problem problem, Where where, int index) {
  EXPECT_EQ(reason.problem, problem) << reason.text;
  EXPECT_EQ(reason.where, where) << reason.text;
  EXPECT_EQ(reason.index, index) << reason.text;
}

const std::vector<kin::Pose> kThreePoints = {mm_deg(0, 0, 0), mm_deg(0.2, 0, 0.1), mm_deg(0, 0.2, 0.2)};

// Finite differences of the plan's leg commands and of the exact legs of its reference
// pose, over the motion after the take-up.
struct Differences {
  double command_speed = 0, command_acceleration = 0;      // mm/s, mm/s^2
  double reference_speed = 0, reference_acceleration = 0;  // mm/s, mm/s^2
  double translational_speed = 0;                          // mm/s of the reference's x, y, z
};

Differences differences(const MovePlan& plan, double dt) {
  Differences out;
  const double t0 = plan.pvt.start_time_s;
  const int n = int(std::floor((plan.duration_s - t0) / dt));
  std::vector<kin::LegVector> command(n + 1), reference(n + 1);
  std::vector<kin::Vec3> xyz(n + 1);
  for (int k = 0; k <= n; ++k) {
    const MoveSample s = sample(plan, t0 + k * dt);
    command[k] = s.leg_command_mm;
    reference[k] = kin::leg_deltas(m3().geometry, s.reference_pose, plan.pivot);
    xyz[k] = s.reference_pose.vector().head<3>();
  }
  for (int k = 1; k <= n; ++k) {
    out.command_speed = std::max(out.command_speed, ((command[k] - command[k - 1]) / dt).cwiseAbs().maxCoeff());
    out.reference_speed =
        std::max(out.reference_speed, ((reference[k] - reference[k - 1]) / dt).cwiseAbs().maxCoeff());
    out.translational_speed = std::max(out.translational_speed, (xyz[k] - xyz[k - 1]).norm() / dt);
    if (k + 1 <= n) {
      out.command_acceleration = std::max(
          out.command_acceleration, ((command[k + 1] - 2 * command[k] + command[k - 1]) / (dt * dt)).cwiseAbs().maxCoeff());
      out.reference_acceleration =
          std::max(out.reference_acceleration,
                   ((reference[k + 1] - 2 * reference[k] + reference[k - 1]) / (dt * dt)).cwiseAbs().maxCoeff());
    }
  }
  return out;
}

// Finite differences never exceed the true maxima but for rounding; the commands are
// cubics between exact knots, whose acceleration may differ from the exact legs' by
// what a nanometre over a segment's length makes of it.
void expect_within_limits(const config::HexapodConfig& config, const MovePlan& plan) {
  const Differences d = differences(plan, 5e-4);
  EXPECT_LE(d.reference_speed, config.legs.max_speed * (1 + 1e-6));
  EXPECT_LE(d.command_speed, config.legs.max_speed * (1 + 1e-6));
  EXPECT_LE(d.reference_acceleration, config.legs.max_acceleration * (1 + 1e-5));
  EXPECT_LE(d.command_acceleration, config.legs.max_acceleration * (1 + 1e-3));
}

// Each leg's largest speed and acceleration as the plan reports them (closed-form
// derivatives through the rotations) against central differences of exact legs. The
// acceleration often peaks at the start, a difference's step away from its first
// sample: the tolerance allows for the jerk over that step.
void expect_reported_peaks(const MovePlan& p) {
  const double dt = 2e-4;
  const int n = int(std::floor((p.duration_s - p.pvt.start_time_s) / dt));
  std::vector<kin::LegVector> legs(n + 1);
  for (int k = 0; k <= n; ++k) {
    legs[k] = kin::leg_deltas(m3().geometry, sample(p, p.pvt.start_time_s + k * dt).reference_pose, p.pivot);
  }
  kin::LegVector speed = kin::LegVector::Zero(), acceleration = kin::LegVector::Zero();
  for (int k = 1; k < n; ++k) {
    speed = speed.cwiseMax(((legs[k + 1] - legs[k - 1]) / (2 * dt)).cwiseAbs());
    acceleration = acceleration.cwiseMax(((legs[k + 1] - 2 * legs[k] + legs[k - 1]) / (dt * dt)).cwiseAbs());
  }
  // The PVT knots' velocities likewise, at each knot. The acceleration may jump at a
  // via point, which puts an error proportional to h into a central difference there:
  // Richardson's extrapolation from h and 2h removes it.
  for (std::size_t k = 1; k + 1 < p.pvt.knot_samples.size(); ++k) {
    const double t = p.pvt.start_time_s + p.pvt.knot_samples[k] / kRate, h = 1e-5;
    const auto central = [&](double step) {
      const kin::LegVector ahead = kin::leg_deltas(m3().geometry, sample(p, t + step).reference_pose, p.pivot);
      const kin::LegVector behind = kin::leg_deltas(m3().geometry, sample(p, t - step).reference_pose, p.pivot);
      return kin::LegVector((ahead - behind) / (2 * step));
    };
    const kin::LegVector velocity = 2 * central(h) - central(2 * h);
    EXPECT_LE((p.pvt.knot_leg_velocity[k] - velocity).cwiseAbs().maxCoeff(), 1e-6) << "knot " << k;
  }
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(p.legs[i].max_speed, speed[i], 1e-4 * m3().legs.max_speed) << "leg " << i + 1;
    EXPECT_NEAR(p.legs[i].max_acceleration, acceleration[i], 2e-3 * m3().legs.max_acceleration) << "leg " << i + 1;
  }
}

TEST(Trajectory, ThreePointsOnTheM3PassEachPointAtItsTime) {
  const PlanRequest request = traj_request();
  const PlanResult r = plan_trajectory(m3(), kThreePoints, at_speed(0.5), request);
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const MovePlan& p = r.plan;
  EXPECT_EQ(p.mode, ExecutionMode::pvt);
  EXPECT_TRUE(p.trajectory());
  EXPECT_EQ(p.from, kThreePoints.front());
  EXPECT_EQ(p.to, kThreePoints.back());
  ASSERT_EQ(p.via.size(), 3u);
  EXPECT_DOUBLE_EQ(p.via.front().time_s, p.pvt.start_time_s);
  EXPECT_DOUBLE_EQ(p.via.back().time_s, p.duration_s);
  for (std::size_t j = 0; j < p.via.size(); ++j) {
    SCOPED_TRACE("point " + std::to_string(j));
    const double t = p.via[j].time_s;
    // On the PVT clock, and a knot of every leg's segments.
    const double samples = (t - p.pvt.start_time_s) * kRate;
    EXPECT_NEAR(samples, std::round(samples), 1e-9);
    EXPECT_NE(std::find(p.pvt.knot_samples.begin(), p.pvt.knot_samples.end(), int(std::lround(samples))),
              p.pvt.knot_samples.end());
    // The reference passes the point, and so do the commanded legs (forward kinematics).
    const MoveSample s = sample(p, t);
    const kin::PoseVector reference_error = s.reference_pose.vector() - kThreePoints[j].vector();
    EXPECT_LE(reference_error.cwiseAbs().maxCoeff(), 1e-12);
    kin::ForwardOptions options;
    options.tolerance = 1e-12;
    const kin::ForwardResult fk = kin::forward_from_deltas(m3().geometry, s.leg_command_mm, kThreePoints[j], p.pivot,
                                                           options);
    ASSERT_TRUE(fk.ok());
    const kin::PoseVector e = fk.pose.vector() - kThreePoints[j].vector();
    EXPECT_LE(e.head<3>().cwiseAbs().maxCoeff(), request.tolerance.translation_mm);
    EXPECT_LE(e.tail<3>().cwiseAbs().maxCoeff(), request.tolerance.rotation_rad);
    // The motors at the point: its exact legs in steps, within the rounding.
    const kin::LegVector legs = kin::leg_deltas(m3().geometry, kThreePoints[j], p.pivot);
    for (int i = 0; i < 6; ++i) {
      const double exact = double(p.legs[i].start_steps) + (legs[i] - p.legs[i].start_mm) * p.steps_per_mm;
      EXPECT_LE(std::abs(s.motor_steps[i] - exact), p.max_rounding_steps + 1e-6) << "leg " << i + 1;
    }
  }
  // No stop at the middle point: the reference moves through it.
  const double t1 = p.via[1].time_s, h = 1e-4;
  const double through =
      (sample(p, t1 + h).reference_pose.vector() - sample(p, t1 - h).reference_pose.vector()).head<3>().norm() /
      (2 * h);
  EXPECT_GT(through, 0.1);
  EXPECT_GT(p.via[1].velocity.head<3>().norm(), 0.1);
  // Every check a plan passes: limits, forward kinematics of the commands against the
  // reference, commands against exact legs in steps.
  const test::DenseResult d = test::dense_check(m3(), p, 4000);
  EXPECT_LE(d.translation_error, request.tolerance.translation_mm);
  EXPECT_LE(d.rotation_error, request.tolerance.rotation_rad);
  EXPECT_LE(d.max_step_error,
            p.max_rounding_steps + p.interpolation_leg_error_mm * p.steps_per_mm * (1 + 1e-3) + 1e-3);
  expect_within_limits(m3(), p);
}

TEST(Trajectory, StartsAndEndsAtRest) {
  const PlanResult r = plan_trajectory(m3(), kThreePoints, at_speed(0.5), traj_request());
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const MovePlan& p = r.plan;
  const double a = m3().legs.max_acceleration;
  // From rest at acceleration <= a, a leg covers at most a dt^2 / 2 in dt.
  for (const auto& [t, toward] : {std::pair{p.pvt.start_time_s, +1.0}, std::pair{p.duration_s, -1.0}}) {
    const double dt = 2e-3;
    const kin::LegVector here = sample(p, t).leg_command_mm;
    const kin::LegVector near = sample(p, t + toward * dt).leg_command_mm;
    EXPECT_LE((near - here).cwiseAbs().maxCoeff(), 0.5 * a * dt * dt * (1 + 1e-3)) << "at t=" << t;
  }
  EXPECT_TRUE(p.via.front().velocity.isZero(0));
  EXPECT_TRUE(p.via.back().velocity.isZero(0));
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(p.pvt.legs[i].back().end_velocity_steps_s, 0);
    std::int64_t sum = p.pvt.start_steps[i];
    for (const PvtSegment& s : p.pvt.legs[i]) sum += s.delta_steps;
    EXPECT_EQ(sum, p.legs[i].end_steps);
  }
  const MoveSample last = sample(p, p.duration_s);
  EXPECT_TRUE(last.finished);
  EXPECT_EQ(last.reference_pose, kThreePoints.back());
  EXPECT_EQ(sample(p, 0).reference_pose, kThreePoints.front());
}

TEST(Trajectory, LegsWithinTheirLimitsWhenTheyLimit) {
  // Far faster than the legs allow: the legs' limits set the timing, and are reached.
  const std::vector<kin::Pose> points = {mm_deg(0, 0, 0), mm_deg(1, 0, 0.5), mm_deg(1, 1, 1, 0, 0, 0.2),
                                         mm_deg(0, 1, 0.5, 0.1, 0, 0)};
  const PlanResult r = plan_trajectory(m3(), points, at_speed(50), traj_request());
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const MovePlan& p = r.plan;
  EXPECT_GE(p.limiting_leg, 0);
  const Differences d = differences(p, 5e-4);
  const double speed_use = d.reference_speed / m3().legs.max_speed;
  const double acceleration_use = std::sqrt(d.reference_acceleration / m3().legs.max_acceleration);
  EXPECT_GE(std::max(speed_use, acceleration_use), 0.99);
  expect_within_limits(m3(), p);
  EXPECT_GE(p.duration_s, p.lower_bound_s);
  EXPECT_EQ(p.pvt.chunks, int((p.pvt.legs[0].size() + 254) / 255));
  expect_reported_peaks(p);
}

TEST(Trajectory, LegVelocityIsContinuousThroughThePoints) {
  const PlanResult r = plan_trajectory(m3(), kThreePoints, at_speed(0.5), traj_request());
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const MovePlan& p = r.plan;
  const double a = m3().legs.max_acceleration, h = 1e-4;
  for (std::size_t j = 1; j + 1 < p.via.size(); ++j) {
    const double t = p.via[j].time_s;
    const kin::LegVector before = (sample(p, t).leg_command_mm - sample(p, t - h).leg_command_mm) / h;
    const kin::LegVector after = (sample(p, t + h).leg_command_mm - sample(p, t).leg_command_mm) / h;
    // One-sided differences h apart differ by at most the acceleration over h.
    EXPECT_LE((after - before).cwiseAbs().maxCoeff(), a * h * (1 + 1e-3)) << "point " << j;
    EXPECT_GT(before.cwiseAbs().maxCoeff(), 0.01) << "point " << j;  // moving, not stopped
  }
}

TEST(Trajectory, PointOutsideTheWorkspaceIsRefusedByIndex) {
  // x's range is +-10 mm, y's +-5 mm.
  const PlanResult last = plan_trajectory(m3(), {mm_deg(0, 0, 0), mm_deg(1, 0, 0), mm_deg(11, 0, 0)},
                                          at_speed(1), traj_request());
  ASSERT_EQ(last.status, PlanStatus::unreachable);
  ASSERT_EQ(last.reasons.size(), 1u) << reasons_of(last);
  expect_reason(last.reasons[0], Problem::axis_range, Where::end, 0);
  EXPECT_EQ(last.reasons[0].point, 2);
  EXPECT_EQ(last.reasons[0].text.rfind("point 2: ", 0), 0u) << last.reasons[0].text;

  const PlanResult middle = plan_trajectory(m3(), {mm_deg(0, 0, 0), mm_deg(0, 6, 0), mm_deg(0, 0, 0.1)},
                                            at_times({0, 2, 4}), traj_request());
  ASSERT_EQ(middle.status, PlanStatus::unreachable);
  ASSERT_FALSE(middle.reasons.empty());
  expect_reason(middle.reasons[0], Problem::axis_range, Where::point, 1);
  EXPECT_EQ(middle.reasons[0].point, 1);
  EXPECT_NE(middle.reasons[0].text.find("point 1: y"), std::string::npos) << middle.reasons[0].text;
}

// A sharp turn near the edge of x's range: every point inside it, the C2 spline through
// them (an unlimited overshoot allowed) overshoots it between points 1 and 2.
const std::vector<kin::Pose> kOvershoot = {mm_deg(0, 0, 0), mm_deg(9.5, 0, 0), mm_deg(9.9, 3, 0),
                                           mm_deg(0, 3, 0)};

TrajectoryShape c2_spline() {
  TrajectoryShape shape;
  shape.overshoot_mm = std::numeric_limits<double>::infinity();
  shape.overshoot_rad = std::numeric_limits<double>::infinity();
  return shape;
}

TEST(Trajectory, PathLeavingTheWorkspaceBetweenPointsIsRefusedNamingThem) {
  const PlanResult r = plan_trajectory(m3(), kOvershoot, at_speed(2), traj_request(), c2_spline());
  ASSERT_EQ(r.status, PlanStatus::unreachable) << reasons_of(r);
  ASSERT_FALSE(r.reasons.empty());
  const Reason& reason = r.reasons[0];
  expect_reason(reason, Problem::axis_range, Where::path, 0);
  EXPECT_GT(reason.value, 10);
  ASSERT_GE(reason.point, 0);
  const std::string between = "between points " + std::to_string(reason.point) + " and " +
                              std::to_string(reason.point + 1) + " at t=";
  EXPECT_EQ(reason.text.rfind(between, 0), 0u) << reason.text;

  // Independently: with x's range widened the same path is planned, and its reference
  // is beyond 10 mm at the reason's time, between the two points it names.
  config::HexapodConfig wide = m3();
  wide.workspace.axes[0].max = 20;
  const PlanResult planned = plan_trajectory(wide, kOvershoot, at_speed(2), traj_request(), c2_spline());
  ASSERT_TRUE(planned.ok()) << reasons_of(planned);
  const MovePlan& p = planned.plan;
  const double t = p.pvt.start_time_s + reason.time_s;
  EXPECT_GT(t, p.via[reason.point].time_s);
  EXPECT_LT(t, p.via[reason.point + 1].time_s);
  EXPECT_NEAR(sample(p, t).reference_pose.x, reason.value, 1e-9);
  double widest = 0;
  for (double u = p.pvt.start_time_s; u <= p.duration_s; u += 1e-3) widest = std::max(widest, sample(p, u).reference_pose.x);
  EXPECT_NEAR(widest, reason.value, 1e-6);  // the reason's value is the largest x
}

TEST(Trajectory, StrokeLeftBetweenPointsIsRefused) {
  // High z with the axis range out of the way: up to 48.5 mm (the legs within their
  // stroke), 20 s there and down again. The C2 spline arcs over 48.5 mm between the two
  // points at 48.5 mm, beyond the legs' stroke (the default path stays at 48.5 mm).
  config::HexapodConfig wide = m3();
  wide.workspace.axes[2] = {-80, 80};
  const kin::LegVector high = kin::leg_deltas(wide.geometry, mm_deg(0, 0, 48.5));
  ASSERT_LT(high.maxCoeff(), wide.geometry.stroke_max[0]);
  const std::vector<kin::Pose> points = {mm_deg(0, 0, 0), mm_deg(0, 0, 48.5), mm_deg(0, 0, 48.5), mm_deg(0, 0, 0)};
  const std::vector<double> times = {0, 90, 110, 200};
  ASSERT_TRUE(plan_trajectory(wide, points, at_times(times), traj_request()).ok());
  const PlanResult r = plan_trajectory(wide, points, at_times(times), traj_request(), c2_spline());
  ASSERT_EQ(r.status, PlanStatus::unreachable) << reasons_of(r);
  ASSERT_FALSE(r.reasons.empty());
  for (const Reason& reason : r.reasons) {
    SCOPED_TRACE(reason.text);
    EXPECT_EQ(reason.problem, Problem::leg_stroke);
    EXPECT_EQ(reason.where, Where::path);
    EXPECT_EQ(reason.point, 1);
    EXPECT_EQ(reason.text.rfind("between points 1 and 2 at t=", 0), 0u);
    EXPECT_NE(reason.text.find("above the stroke maximum"), std::string::npos);
    EXPECT_GT(reason.value, wide.geometry.stroke_max[reason.index]);
    EXPECT_GT(reason.time_s, times[1]);
    EXPECT_LT(reason.time_s, times[2]);
  }
}

TEST(Trajectory, TimesTooShortAreRefusedNamingLegQuantityAndLimit) {
  // Times on the sample clock, so that doubling them is the same spline twice as slow.
  const std::vector<double> times = {0, 64 / kRate, 128 / kRate};
  const PlanResult r = plan_trajectory(m3(), kThreePoints, at_times(times), traj_request());
  ASSERT_EQ(r.status, PlanStatus::invalid_request);
  ASSERT_FALSE(r.reasons.empty());
  double needed = 1;
  for (const Reason& reason : r.reasons) {
    SCOPED_TRACE(reason.text);
    EXPECT_EQ(reason.problem, Problem::leg_limit);
    ASSERT_GE(reason.index, 0);
    ASSERT_LE(reason.index, 5);
    EXPECT_GT(reason.value, reason.limit);
    const bool speed = reason.unit == "mm/s";
    EXPECT_EQ(reason.limit, speed ? m3().legs.max_speed : m3().legs.max_acceleration);
    const std::string leg = "leg " + std::to_string(reason.index + 1) + (speed ? " speed " : " acceleration ");
    EXPECT_NE(reason.text.find(leg), std::string::npos);
    EXPECT_NE(reason.text.find("is above the limit"), std::string::npos);
    EXPECT_GE(reason.time_s, 0);
    EXPECT_LE(reason.time_s, times.back());
    needed = std::max(needed, speed ? reason.value / reason.limit : std::sqrt(reason.value / reason.limit));
  }
  // The same times scaled by what the reasons say is needed pass, and the named legs
  // then reach their limits within the sampling.
  std::vector<double> slower;
  for (double t : times) slower.push_back(std::ceil(t * needed * 1.001 * kRate) / kRate);
  const PlanResult ok = plan_trajectory(m3(), kThreePoints, at_times(slower), traj_request());
  ASSERT_TRUE(ok.ok()) << reasons_of(ok);
  expect_within_limits(m3(), ok.plan);

  // Sixteen times the times, still on the sample clock: the same spline 16 times as
  // slow, so each named leg's speed is the reported one / 16 and its acceleration / 256
  // (finite differences of the exact legs of the reference; the acceleration peaks
  // may lie at a point, so the difference next to it stands for it).
  std::vector<double> sixteen;
  for (double t : times) sixteen.push_back(16 * t);
  const PlanResult slow = plan_trajectory(m3(), kThreePoints, at_times(sixteen), traj_request());
  ASSERT_TRUE(slow.ok()) << reasons_of(slow);
  const MovePlan& p = slow.plan;
  const double dt = 1e-4;
  const int n = int(std::floor(p.duration_s / dt));
  std::vector<kin::LegVector> legs(n + 1);
  for (int k = 0; k <= n; ++k) legs[k] = kin::leg_deltas(m3().geometry, sample(p, k * dt).reference_pose, p.pivot);
  kin::LegVector speed = kin::LegVector::Zero(), acceleration = kin::LegVector::Zero();
  for (int k = 1; k < n; ++k) {
    speed = speed.cwiseMax(((legs[k + 1] - legs[k - 1]) / (2 * dt)).cwiseAbs());
    acceleration = acceleration.cwiseMax(((legs[k + 1] - 2 * legs[k] + legs[k - 1]) / (dt * dt)).cwiseAbs());
  }
  for (const Reason& reason : r.reasons) {
    const int i = reason.index;
    const bool is_speed = reason.unit == "mm/s";
    const double expected = is_speed ? reason.value / 16 : reason.value / 256;
    EXPECT_NEAR(is_speed ? speed[i] : acceleration[i], expected, 2e-3 * expected) << reason.text;
  }
}

TEST(Trajectory, GivenTimesAreKeptOnTheSampleClock) {
  const std::vector<double> times = {0, 0.7, 1.5};
  const PlanResult r = plan_trajectory(m3(), kThreePoints, at_times(times), traj_request());
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  ASSERT_EQ(r.plan.via.size(), 3u);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(r.plan.via[j].time_s - r.plan.pvt.start_time_s, std::round(times[j] * kRate) / kRate, 1e-12);
  }
  expect_within_limits(m3(), r.plan);
}

TEST(Trajectory, SpeedSetsTheLargestTranslationalSpeed) {
  // Slow enough for the legs: the platform's speed is the one asked for, and half the
  // speed takes twice the time (the same shape, slower).
  const PlanResult fast = plan_trajectory(m3(), kThreePoints, at_speed(0.2), traj_request());
  const PlanResult slow = plan_trajectory(m3(), kThreePoints, at_speed(0.1), traj_request());
  ASSERT_TRUE(fast.ok()) << reasons_of(fast);
  ASSERT_TRUE(slow.ok()) << reasons_of(slow);
  EXPECT_EQ(fast.plan.limiting_quantity, "translational speed");
  EXPECT_EQ(fast.plan.limiting_leg, -1);
  const double fast_speed = differences(fast.plan, 2e-4).translational_speed;
  const double slow_speed = differences(slow.plan, 2e-4).translational_speed;
  EXPECT_LE(fast_speed, 0.2 * (1 + 1e-6));
  EXPECT_GE(fast_speed, 0.2 * 0.995);
  EXPECT_LE(slow_speed, 0.1 * (1 + 1e-6));
  EXPECT_GE(slow_speed, 0.1 * 0.995);
  const double fast_motion = fast.plan.duration_s - fast.plan.pvt.start_time_s;
  const double slow_motion = slow.plan.duration_s - slow.plan.pvt.start_time_s;
  EXPECT_NEAR(slow_motion, 2 * fast_motion, 3.0 / kRate);  // each rounded to the sample clock
  // Far faster than the legs allow: the legs hold it, the same time at any such speed.
  const PlanResult fastest = plan_trajectory(m3(), kThreePoints, at_speed(100), traj_request());
  const PlanResult faster = plan_trajectory(m3(), kThreePoints, at_speed(200), traj_request());
  ASSERT_TRUE(fastest.ok() && faster.ok());
  EXPECT_NE(fastest.plan.limiting_leg, -1);
  EXPECT_NEAR(fastest.plan.duration_s, faster.plan.duration_s, 1.5 / kRate);
  EXPECT_LT(differences(fastest.plan, 2e-4).translational_speed, 100);
}

TEST(Trajectory, RotationOnlyTakesWhatTheLegsNeed) {
  // No translation at all: the speed cannot time it, the legs' limits do.
  const std::vector<kin::Pose> points = {mm_deg(0, 0, 0), mm_deg(0, 0, 0, 0.5, 0, 1.5), mm_deg(0, 0, 0, -0.5, 1, 1)};
  const PlanResult r = plan_trajectory(m3(), points, at_speed(1), traj_request());
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  EXPECT_GE(r.plan.limiting_leg, 0);
  const Differences d = differences(r.plan, 5e-4);
  EXPECT_GE(std::max(d.reference_speed / m3().legs.max_speed,
                     std::sqrt(d.reference_acceleration / m3().legs.max_acceleration)),
            0.99);
  expect_within_limits(m3(), r.plan);
  expect_reported_peaks(r.plan);
}

TEST(Trajectory, BacklashTakeUpComesFirst) {
  PlanRequest request = traj_request();
  // Each leg last moved against its first direction here.
  const PlanResult free = plan_trajectory(m3(), kThreePoints, at_speed(0.5), request);
  ASSERT_TRUE(free.ok());
  for (int i = 0; i < 6; ++i) request.backlash.last_direction[i] = -free.plan.legs[i].start_direction;
  const PlanResult r = plan_trajectory(m3(), kThreePoints, at_speed(0.5), request);
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const MovePlan& p = r.plan;
  EXPECT_GT(p.take_up.duration_s, 0);
  EXPECT_DOUBLE_EQ(p.via.front().time_s, p.take_up.duration_s);
  EXPECT_DOUBLE_EQ(p.duration_s - p.take_up.duration_s, free.plan.duration_s);
  const MoveSample during = sample(p, 0.5 * p.take_up.duration_s);
  EXPECT_TRUE(during.taking_up);
  EXPECT_EQ(during.reference_pose, kThreePoints.front());
  // The same reference after the take-up as without one.
  for (double u : {0.1, 0.5, 0.9}) {
    const double t = u * free.plan.duration_s;
    EXPECT_EQ(sample(p, p.take_up.duration_s + t).reference_pose, sample(free.plan, t).reference_pose);
  }
}

TEST(Trajectory, TwentyPointsAroundACircle) {
  std::vector<kin::Pose> points{mm_deg(0, 0, 0)};
  for (int k = 1; k < 20; ++k) {
    const double a = 2 * std::numbers::pi * k / 19;
    points.push_back(mm_deg(0.5 * std::sin(a), 0.5 - 0.5 * std::cos(a), 0.02 * k, 0, 0, 0.01 * k));
  }
  const PlanRequest request = traj_request();
  const PlanResult r = plan_trajectory(m3(), points, at_speed(0.4), request);
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const MovePlan& p = r.plan;
  ASSERT_EQ(p.via.size(), 20u);
  for (std::size_t j = 0; j < 20; ++j) {
    EXPECT_LE((sample(p, p.via[j].time_s).reference_pose.vector() - points[j].vector()).cwiseAbs().maxCoeff(), 1e-12);
  }
  const test::DenseResult d = test::dense_check(m3(), p, 6000);
  EXPECT_LE(d.translation_error, request.tolerance.translation_mm);
  EXPECT_LE(d.rotation_error, request.tolerance.rotation_rad);
  expect_within_limits(m3(), p);
}

TEST(Trajectory, RequestsItCannotRunAreRefused) {
  const auto refused = [](const std::vector<kin::Pose>& points, const TrajectoryTiming& timing,
                          const PlanRequest& request, const std::string& says) {
    const PlanResult r = plan_trajectory(m3(), points, timing, request);
    EXPECT_EQ(r.status, PlanStatus::invalid_request) << says;
    const std::string text = reasons_of(r);
    EXPECT_NE(text.find(says), std::string::npos) << text;
  };
  PlanRequest ecam;
  refused(kThreePoints, at_speed(1), ecam, "mode must be pvt");
  PlanRequest s_curve = traj_request();
  s_curve.profile = ProfileKind::s_curve;
  refused(kThreePoints, at_speed(1), s_curve, "profile must be trapezoid");
  refused({mm_deg(0, 0, 0)}, at_speed(1), traj_request(), "at least two points");
  refused(kThreePoints, TrajectoryTiming{}, traj_request(), "either a speed or the times");
  TrajectoryTiming both = at_times({0, 1, 2});
  both.speed_mm_s = 1;
  refused(kThreePoints, both, traj_request(), "either a speed or the times");
  refused(kThreePoints, at_speed(0), traj_request(), "speed 0 mm/s");
  refused(kThreePoints, at_times({0, 1}), traj_request(), "2 times for 3 points");
  refused(kThreePoints, at_times({0.5, 1, 2}), traj_request(), "time 0 is 0.5 s");
  refused(kThreePoints, at_times({0, 1, 1}), traj_request(), "time 2 (1 s) is not a PVT sample");
  refused({mm_deg(0, 0, 0), mm_deg(0, 0, 0.1), mm_deg(0, 0, 0.1)}, at_speed(1), traj_request(),
          "points 1 and 2 are the same pose");
  refused({mm_deg(0, 0, 0), mm_deg(0, 0, NAN)}, at_speed(1), traj_request(), "point 1 z is not a finite number");
}

}  // namespace
}  // namespace hexapod::motion
