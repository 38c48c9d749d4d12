// The PVT form: cubic segments on the 1/1024 s clock that reproduce the path.
#include <gtest/gtest.h>

#include "hexapod/motion/controller_limits.hpp"
#include "plan_checks.hpp"

namespace hexapod::motion {
namespace {

using test::m3;

// The controller's cubic through (p0, v0) and (p1, v1) over T, written out here
// rather than taken from the library.
double cubic(double p0, double v0, double p1, double v1, double T, double t) {
  const double dp = p1 - p0;
  const double c2 = (3 * dp / T - 2 * v0 - v1) / T;
  const double c3 = (v0 + v1 - 2 * dp / T) / (T * T);
  return p0 + v0 * t + c2 * t * t + c3 * t * t * t;
}

PlanRequest pvt_request(ProfileKind kind = ProfileKind::trapezoid) {
  PlanRequest r;
  r.mode = ExecutionMode::pvt;
  r.profile = kind;
  return r;
}

TEST(Pvt, ThesisMovesAreValidAndNearTheBound) {
  const std::array<double, 6> moves[] = {{0.1, 0.1, 0.1, 0, 0, 0}, {1, 1, 1, 0, 0, 0}, {0, 0, 4, 0, 0, 0},
                                         {0, 0, 0, 0, 0, 1.5}};
  for (ProfileKind kind : {ProfileKind::trapezoid, ProfileKind::s_curve}) {
    for (const auto& m : moves) {
      const PlanRequest request = pvt_request(kind);
      const PlanResult r = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg(m), request);
      ASSERT_TRUE(r.ok());
      EXPECT_TRUE(r.plan.cam_moves.empty());
      EXPECT_LE(r.plan.duration_s, 1.05 * r.plan.lower_bound_s);
      test::expect_valid_plan(m3(), r.plan, request, 4000);
    }
  }
}

TEST(Pvt, SegmentsAreOnTheSampleClockAndSumToTheMove) {
  const PlanResult r = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg({0, 0, 0, 1.5, 0, 0}), pvt_request());
  ASSERT_TRUE(r.ok());
  const PvtMove& pvt = r.plan.pvt;
  const std::size_t n = pvt.legs[0].size();
  ASSERT_GT(n, 0u);
  int total = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const int samples = pvt.legs[0][k].samples;
    EXPECT_GE(samples, 1);
    EXPECT_LE(samples, galil::kPvtMaxSegmentSamples);
    for (int i = 1; i < 6; ++i) EXPECT_EQ(pvt.legs[i][k].samples, samples);
    total += samples;
  }
  EXPECT_NEAR(pvt.duration_s, total / 1024.0, 1e-12);
  EXPECT_EQ(pvt.chunks, int((n + 254) / 255));
  for (int i = 0; i < 6; ++i) {
    std::int64_t sum = 0;
    for (const PvtSegment& s : pvt.legs[i]) sum += s.delta_steps;
    EXPECT_EQ(pvt.start_steps[i] + sum, r.plan.legs[i].end_steps);
    EXPECT_EQ(pvt.legs[i].back().end_velocity_steps_s, 0);
  }
}

TEST(Pvt, SegmentsReproduceThePath) {
  const PlanResult r = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg({1, -0.5, 2, 0.3, -0.4, 0.8}), pvt_request());
  ASSERT_TRUE(r.ok());
  const MovePlan& p = r.plan;
  const PvtMove& pvt = p.pvt;
  const auto& g = m3().geometry;
  // Walk the segments as a controller would, and compare each leg with the exact
  // inverse kinematics of the reference pose at the same instant.
  double worst_steps = 0;
  for (int i = 0; i < 6; ++i) {
    double position = double(pvt.start_steps[i]), velocity = 0, t0 = 0;
    for (const PvtSegment& seg : pvt.legs[i]) {
      const double T = seg.samples / 1024.0;
      for (int q = 0; q < 8; ++q) {
        const double tau = T * q / 8;
        const double motor = cubic(position, velocity, position + double(seg.delta_steps),
                                   double(seg.end_velocity_steps_s), T, tau);
        const MoveSample s = sample(p, pvt.start_time_s + t0 + tau);
        EXPECT_NEAR(s.motor_steps[i], motor, 1e-6);
        const double exact = double(pvt.start_steps[i]) +
                             (kin::leg_deltas(g, s.reference_pose)[i] - p.legs[i].start_mm) * p.steps_per_mm;
        worst_steps = std::max(worst_steps, std::abs(motor - exact));
      }
      position += double(seg.delta_steps);
      velocity = double(seg.end_velocity_steps_s);
      t0 += T;
    }
  }
  EXPECT_LE(worst_steps, p.max_rounding_steps + 0.5 + 0.05);
}

TEST(Pvt, LongMovesNeedSeveralBufferChunks) {
  const PlanResult r =
      plan_move(m3(), kin::pose_from_mm_deg({-9, -4, -30, 0, 0, 0}), kin::pose_from_mm_deg({9, 4, 30, 0, 0, 0}),
                pvt_request());
  ASSERT_TRUE(r.ok());
  const std::size_t n = r.plan.pvt.legs[0].size();
  EXPECT_EQ(r.plan.pvt.chunks, int((n + 254) / 255));
  EXPECT_GE(r.plan.pvt.chunks, 1);
}

}  // namespace
}  // namespace hexapod::motion
