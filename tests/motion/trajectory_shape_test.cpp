// plan_trajectory's shape between the points (issue 24, item 12): by default no
// coordinate leaves the interval spanned by two consecutive points between them; with
// an overshoot tolerance, by no more than it; the velocity is continuous at the points
// and the legs stay within their limits either way. Checked on the plan's reference,
// sampled densely, and on its leg commands by the kinematics library (dense_check).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <string>

#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/motion/trajectory.hpp"
#include "plan_checks.hpp"
#include "trajectory_support.hpp"

// A namespace of its own: the unity build puts this file beside trajectory_test.cpp.
namespace hexapod::motion::trajectory_shape_test {
namespace {

using test::m3;

constexpr double kRate = 1024.0;       // PVT samples per second
constexpr double kEpsilonMm = 1e-12;   // mm: rounding in evaluating a cubic
constexpr double kEpsilonRad = 1e-14;  // rad
constexpr double kInfinity = std::numeric_limits<double>::infinity();

using test::at_speed;
using test::mm_deg;
using test::traj_request;

TrajectoryShape overshoot(double mm, double rad) {
  TrajectoryShape s;
  s.overshoot_mm = mm;
  s.overshoot_rad = rad;
  return s;
}

std::string reasons_of(const PlanResult& r) {
  std::string out;
  for (const Reason& reason : r.reasons) out += reason.text + "\n";
  return out;
}

// The issue's example: from (0, 0, 1) mm through three points at 0.5 mm/s. The C2
// spline took y to -0.0948 mm (the points span 0..0.2), x to 0.2512, z to 0.0736.
const std::vector<kin::Pose> kIssuePoints = {mm_deg(0, 0, 1), mm_deg(0.2, 0, 0.1), mm_deg(0, 0.2, 0.2),
                                             mm_deg(0, 0.2, 0.3)};

// How far the plan's reference passes beyond the interval of the two points around it,
// the worst over the motion: sampled every `dt` s and at each via time.
struct Excursion {
  double mm = 0, rad = 0;  // the largest, translations and rotations apart
  int segment = -1, axis = -1;
  double time_s = 0;  // plan time of the larger of the two (in its axis' units)
};

Excursion excursion(const MovePlan& plan, double dt = 2e-4) {
  Excursion out;
  double worst = -1;
  for (std::size_t j = 0; j + 1 < plan.via.size(); ++j) {
    const kin::PoseVector p0 = plan.via[j].pose.vector(), p1 = plan.via[j + 1].pose.vector();
    const double t0 = plan.via[j].time_s, t1 = plan.via[j + 1].time_s;
    const int n = std::max(64, int(std::ceil((t1 - t0) / dt)));
    for (int k = 0; k <= n; ++k) {
      const double t = t0 + (t1 - t0) * k / n;
      const kin::PoseVector p = sample(plan, t).reference_pose.vector();
      for (int a = 0; a < 6; ++a) {
        const double beyond = std::max({0.0, p[a] - std::max(p0[a], p1[a]), std::min(p0[a], p1[a]) - p[a]});
        double& kept = a < 3 ? out.mm : out.rad;
        kept = std::max(kept, beyond);
        const double relative = beyond / (a < 3 ? 1.0 : 1e-3);  // 1 mm against 1 mrad, for "worst"
        if (relative > worst) worst = relative, out.segment = int(j), out.axis = a, out.time_s = t;
      }
    }
  }
  return out;
}

// The reference's velocity on both sides of every point against the plan's velocity
// there: the largest difference, mm/s or rad/s (one-sided differences 1 us wide).
double velocity_jump(const MovePlan& plan) {
  const double h = 1e-6;
  double worst = 0;
  for (std::size_t j = 1; j + 1 < plan.via.size(); ++j) {
    const double t = plan.via[j].time_s;
    const kin::PoseVector here = sample(plan, t).reference_pose.vector();
    const kin::PoseVector before = (here - sample(plan, t - h).reference_pose.vector()) / h;
    const kin::PoseVector after = (sample(plan, t + h).reference_pose.vector() - here) / h;
    worst = std::max({worst, (before - plan.via[j].velocity).cwiseAbs().maxCoeff(),
                      (after - plan.via[j].velocity).cwiseAbs().maxCoeff()});
  }
  return worst;
}

// The legs' limits and the tolerance, as the trajectory tests check them: finite
// differences of the exact legs of the reference and of the commands.
void expect_legs_within_limits(const MovePlan& plan, const PlanRequest& request) {
  const test::DenseResult d = test::dense_check(m3(), plan, 4000);
  EXPECT_LE(d.max_speed, m3().legs.max_speed * (1 + 1e-6));
  EXPECT_LE(d.max_command_speed, m3().legs.max_speed * (1 + 1e-6));
  EXPECT_LE(d.max_acceleration, m3().legs.max_acceleration * (1 + 1e-5));
  EXPECT_LE(d.translation_error, request.tolerance.translation_mm);
  EXPECT_LE(d.rotation_error, request.tolerance.rotation_rad);
  // The reported peaks are the largest along the path, within the sampling.
  for (int i = 0; i < 6; ++i) {
    EXPECT_LE(plan.legs[i].max_speed, m3().legs.max_speed * (1 + 1e-6)) << "leg " << i + 1;
    EXPECT_LE(plan.legs[i].max_acceleration, m3().legs.max_acceleration * (1 + 1e-6)) << "leg " << i + 1;
  }
}

double motion_time(const MovePlan& p) { return p.duration_s - p.pvt.start_time_s; }

TEST(TrajectoryShape, TheIssuesExampleStaysWithinEachPairOfPoints) {
  const PlanRequest request = traj_request();
  const PlanResult r = plan_trajectory(m3(), kIssuePoints, at_speed(0.5), request);
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  const Excursion e = excursion(r.plan);
  EXPECT_LE(e.mm, kEpsilonMm) << "axis " << e.axis << " between points " << e.segment << " and " << e.segment + 1
                              << " at t=" << e.time_s;
  EXPECT_LE(e.rad, kEpsilonRad);
  EXPECT_LE(velocity_jump(r.plan), 1e-5);
  expect_legs_within_limits(r.plan, request);
  // The points are passed exactly, at their times.
  for (std::size_t j = 0; j < kIssuePoints.size(); ++j) {
    const kin::PoseVector at = sample(r.plan, r.plan.via[j].time_s).reference_pose.vector();
    EXPECT_LE((at - kIssuePoints[j].vector()).cwiseAbs().maxCoeff(), 1e-12) << "point " << j;
  }

  // The C2 spline (an unlimited overshoot) does what the issue saw: y down to about
  // -0.095 mm between points 0 and 1, x past 0.2, z below 0.1.
  const PlanResult smooth =
      plan_trajectory(m3(), kIssuePoints, at_speed(0.5), request, overshoot(kInfinity, kInfinity));
  ASSERT_TRUE(smooth.ok()) << reasons_of(smooth);
  const Excursion s = excursion(smooth.plan);
  EXPECT_GT(s.mm, 0.09);
  EXPECT_EQ(s.axis, 1);
  EXPECT_EQ(s.segment, 0);
  std::printf("issue example: %.4f s shape-preserving, %.4f s C2 spline (ratio %.3f), C2 excursion %.4f mm\n",
              motion_time(r.plan), motion_time(smooth.plan), motion_time(r.plan) / motion_time(smooth.plan), s.mm);
}

// How much longer the shape-preserving path takes than the C2 spline did, at the same
// speed and leg limits (the same timing: one uniform scale): printed for
// docs/performance.md, bounded generously. A point where every axis turns round or
// stays is passed at rest, which is most of the issue example's 18 %.
TEST(TrajectoryShape, DurationsAgainstTheC2Spline) {
  std::vector<kin::Pose> circle{mm_deg(0, 0, 0)};
  for (int k = 1; k < 20; ++k) {
    const double a = 2 * std::numbers::pi * k / 19;
    circle.push_back(mm_deg(0.5 * std::sin(a), 0.5 - 0.5 * std::cos(a), 0.02 * k, 0, 0, 0.01 * k));
  }
  const struct {
    const char* name;
    std::vector<kin::Pose> points;
    double speed;  // mm/s
  } cases[] = {
      {"issue 24 example from (0,0,1)", kIssuePoints, 0.5},
      {"issue 18 three points from (0,0,0)", {mm_deg(0, 0, 0), mm_deg(0.2, 0, 0.1), mm_deg(0, 0.2, 0.2)}, 0.5},
      {"twenty points round a 1 mm circle", circle, 0.4},
      {"four points, legs limiting",
       {mm_deg(0, 0, 0), mm_deg(1, 0, 0.5), mm_deg(1, 1, 1, 0, 0, 0.2), mm_deg(0, 1, 0.5, 0.1, 0, 0)},
       50},
  };
  for (const auto& c : cases) {
    const PlanResult shaped = plan_trajectory(m3(), c.points, at_speed(c.speed), traj_request());
    const PlanResult smooth =
        plan_trajectory(m3(), c.points, at_speed(c.speed), traj_request(), overshoot(kInfinity, kInfinity));
    ASSERT_TRUE(shaped.ok() && smooth.ok()) << c.name << ": " << reasons_of(shaped) << reasons_of(smooth);
    const double ratio = motion_time(shaped.plan) / motion_time(smooth.plan);
    std::printf("%s at %g mm/s: %.4f s shape-preserving, %.4f s C2 spline, ratio %.3f\n", c.name, c.speed,
                motion_time(shaped.plan), motion_time(smooth.plan), ratio);
    EXPECT_LE(ratio, 1.5) << c.name;
  }
}

TEST(TrajectoryShape, AToleranceBoundsTheOvershootAndIsRefusedBelowZero) {
  const PlanRequest request = traj_request();
  for (const double tolerance : {0.001, 0.01, 0.05}) {
    SCOPED_TRACE("tolerance " + std::to_string(tolerance) + " mm");
    const PlanResult r =
        plan_trajectory(m3(), kIssuePoints, at_speed(0.5), request, overshoot(tolerance, tolerance * 1e-3));
    ASSERT_TRUE(r.ok()) << reasons_of(r);
    const Excursion e = excursion(r.plan);
    EXPECT_LE(e.mm, tolerance + kEpsilonMm);
    EXPECT_GT(e.mm, 0.5 * tolerance);  // it uses what it is given: smoother than the monotone path
    EXPECT_LE(velocity_jump(r.plan), 1e-5);
    expect_legs_within_limits(r.plan, request);
    std::printf("tolerance %.3f mm: %.4f s, excursion %.5f mm\n", tolerance, motion_time(r.plan), e.mm);
  }
  for (const double bad : {-0.001, double(NAN)}) {
    const PlanResult r = plan_trajectory(m3(), kIssuePoints, at_speed(0.5), request, overshoot(bad, 0));
    EXPECT_EQ(r.status, PlanStatus::invalid_request);
    EXPECT_NE(reasons_of(r).find("overshoot tolerance"), std::string::npos) << reasons_of(r);
    EXPECT_FALSE(r.ok());
  }
}

// Deterministic uniform numbers in [lo, hi): std::mt19937's output is specified, the
// standard distributions are not.
struct Random {
  std::mt19937 engine{20241224u};
  double uniform(double lo, double hi) { return lo + (hi - lo) * (double(engine()) / 4294967296.0); }
  bool chance(double p) { return uniform(0, 1) < p; }
};

TEST(TrajectoryShape, RandomTrajectoriesStayWithinEachPairOfPoints) {
  Random random;
  const PlanRequest request = traj_request();
  int planned = 0, spline_overshoots = 0;
  double ratio_min = kInfinity, ratio_max = 0, ratio_sum = 0;
  for (int c = 0; c < 40; ++c) {
    SCOPED_TRACE("case " + std::to_string(c));
    const int n = 3 + int(random.uniform(0, 6));
    std::vector<kin::Pose> points{mm_deg(random.uniform(-1, 1), random.uniform(-1, 1), random.uniform(-1, 1))};
    for (int k = 1; k < n; ++k) {
      kin::PoseVector v = points.back().vector();
      // Some coordinates stay (flat stretches), the others go anywhere within a few mm
      // and a few tenths of a degree.
      for (int a = 0; a < 6; ++a) {
        if (random.chance(0.3)) continue;
        v[a] = a < 3 ? random.uniform(-2, 2) : kin::deg_to_rad(random.uniform(-0.2, 0.2));
      }
      if ((v - points.back().vector()).head<3>().norm() < 0.05) v[2] += 0.1;  // never the same pose
      points.push_back(kin::Pose::from_vector(v));
    }
    const double speed = random.uniform(0.2, 1.5);
    const PlanResult r = plan_trajectory(m3(), points, at_speed(speed), request);
    ASSERT_TRUE(r.ok()) << reasons_of(r);
    ++planned;
    const Excursion e = excursion(r.plan, 1e-3);
    EXPECT_LE(e.mm, kEpsilonMm) << "axis " << e.axis << " between points " << e.segment << " and " << e.segment + 1
                                << " at t=" << e.time_s;
    EXPECT_LE(e.rad, kEpsilonRad) << "axis " << e.axis << " between points " << e.segment << " and " << e.segment + 1
                                  << " at t=" << e.time_s;
    EXPECT_LE(velocity_jump(r.plan), 1e-5);
    expect_legs_within_limits(r.plan, request);
    EXPECT_GE(r.plan.duration_s, r.plan.lower_bound_s);

    // The same points at given times (the speed plan's, a quarter longer): the same
    // shape rules with times instead of a speed.
    TrajectoryTiming times;
    for (const ViaPoint& via : r.plan.via) {
      times.times_s.push_back(std::round((via.time_s - r.plan.pvt.start_time_s) * 1.25 * kRate) / kRate);
    }
    const PlanResult timed = plan_trajectory(m3(), points, times, request);
    ASSERT_TRUE(timed.ok()) << reasons_of(timed);
    const Excursion te = excursion(timed.plan, 1e-3);
    EXPECT_LE(te.mm, kEpsilonMm);
    EXPECT_LE(te.rad, kEpsilonRad);

    // What the C2 spline would have done, and how much longer the monotone path takes.
    const PlanResult smooth = plan_trajectory(m3(), points, at_speed(speed), request, overshoot(kInfinity, kInfinity));
    ASSERT_TRUE(smooth.ok()) << reasons_of(smooth);
    const Excursion se = excursion(smooth.plan, 1e-3);
    spline_overshoots += se.mm > 1e-3 || se.rad > 1e-6;
    const double ratio = motion_time(r.plan) / motion_time(smooth.plan);
    ratio_min = std::min(ratio_min, ratio), ratio_max = std::max(ratio_max, ratio), ratio_sum += ratio;
  }
  // The cases are ones the C2 spline takes beyond the points: the test tells them apart.
  EXPECT_GE(spline_overshoots, 30);
  std::printf(
      "%d random trajectories, %d overshoot with the C2 spline; duration monotone / C2: min %.3f, mean %.3f, "
      "max %.3f\n",
      planned, spline_overshoots, ratio_min, ratio_sum / planned, ratio_max);
}

// The workspace check along the path still refuses a path that leaves it between the
// points, now only where an overshoot is allowed: a sharp turn near the edge of x's
// range (+-10 mm) stays within it by default.
TEST(TrajectoryShape, ASharpTurnNearTheEdgeStaysInsideByDefault) {
  const std::vector<kin::Pose> points = {mm_deg(0, 0, 0), mm_deg(9.5, 0, 0), mm_deg(9.9, 3, 0), mm_deg(0, 3, 0)};
  const PlanRequest request = traj_request();
  const PlanResult r = plan_trajectory(m3(), points, at_speed(2), request);
  ASSERT_TRUE(r.ok()) << reasons_of(r);
  double widest = 0;
  for (double t = r.plan.pvt.start_time_s; t <= r.plan.duration_s; t += 1e-3) {
    widest = std::max(widest, sample(r.plan, t).reference_pose.x);
  }
  EXPECT_LE(widest, 9.9 + kEpsilonMm);
  expect_legs_within_limits(r.plan, request);
  const PlanResult loose = plan_trajectory(m3(), points, at_speed(2), request, overshoot(1, 0));
  ASSERT_EQ(loose.status, PlanStatus::unreachable) << reasons_of(loose);
  EXPECT_EQ(loose.reasons[0].problem, Problem::axis_range);
  EXPECT_EQ(loose.reasons[0].where, Where::path);
}

}  // namespace
}  // namespace hexapod::motion::trajectory_shape_test
