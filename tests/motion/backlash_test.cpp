// Backlash take-up: legs that reverse turn their motors through the screw's lost
// motion before the cam starts, so every leg starts moving the platform at once.
#include <gtest/gtest.h>

#include "plan_checks.hpp"

namespace hexapod::motion {
namespace {

using test::m3;

constexpr double kStepsPerMm = 200000;

TEST(Backlash, ReversingLegsTakeUpBeforeTheCam) {
  // z +1 mm: every leg lengthens. All last moved shortening: all six take up.
  PlanRequest request;
  request.backlash.last_direction = {-1, -1, -1, -1, -1, -1};
  const PlanResult r = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg({0, 0, 1, 0, 0, 0}), request);
  ASSERT_TRUE(r.ok());
  const MovePlan& p = r.plan;
  const double backlash_um[6] = {6.13, 5.073, 5.700, 4.44, 7.18, 6.22};  // spec, eq. 3.22
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(p.legs[i].start_direction, 1);
    EXPECT_EQ(p.end_directions[i], 1);
    EXPECT_EQ(p.take_up.steps[i], std::llround(backlash_um[i] * 1e-3 * kStepsPerMm)) << i;
    // The cam's first point is the motor after the take-up.
    EXPECT_EQ(p.cam_moves[0].motor_steps[0][i], p.legs[i].start_steps + p.take_up.steps[i]);
  }
  // The largest take-up (leg 5, 7.18 um) as a triangle at 2 mm/s^2: 2 sqrt(b / a).
  EXPECT_NEAR(p.take_up.duration_s, 2 * std::sqrt(7.18e-3 / 2.0), 2e-3);
  EXPECT_GE(p.take_up.duration_s, 2 * std::sqrt(7.18e-3 / 2.0));
  EXPECT_NEAR(p.cam_moves[0].start_time_s, p.take_up.duration_s, 1e-12);
  EXPECT_NEAR(p.duration_s, p.take_up.duration_s + p.cam_moves[0].duration_s, 1e-12);

  // During the take-up the platform stays at the start; the motors move, within their limits.
  const MoveSample half = sample(p, p.take_up.duration_s / 2);
  EXPECT_TRUE(half.taking_up);
  EXPECT_EQ(half.reference_pose, kin::Pose{});
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(half.motor_steps[i], double(p.legs[i].start_steps));
    EXPECT_LT(half.motor_steps[i], double(p.legs[i].start_steps + p.take_up.steps[i]));
    EXPECT_LE(p.take_up.profiles[i].peak_velocity(), 0.9 * kStepsPerMm);
    EXPECT_LE(p.take_up.profiles[i].peak_acceleration(), 2.0 * kStepsPerMm);
  }
  EXPECT_EQ(p.take_up.speed_steps_s % 2, 0);
  EXPECT_EQ(p.take_up.acceleration_steps_s2 % 1024, 0);
  const MoveSample done = sample(p, p.take_up.duration_s + 1e-9);
  EXPECT_FALSE(done.taking_up);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(done.motor_steps[i], double(p.legs[i].start_steps + p.take_up.steps[i]), 1e-3);
  }
  test::expect_valid_plan(m3(), p, request, 3000);
}

TEST(Backlash, OnlyLegsThatReverseTakeUp) {
  // x +4 mm: legs 1, 2, 4 lengthen, legs 3, 5, 6 shorten (spec reference values).
  PlanRequest request;
  request.backlash.last_direction = {1, 1, 1, 1, 1, 0};
  const PlanResult r = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg({4, 0, 0, 0, 0, 0}), request);
  ASSERT_TRUE(r.ok());
  const MovePlan& p = r.plan;
  const int expected_direction[6] = {1, 1, -1, 1, -1, -1};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(p.legs[i].start_direction, expected_direction[i]) << i;
    EXPECT_EQ(p.end_directions[i], expected_direction[i]) << i;
  }
  EXPECT_EQ(p.take_up.steps[0], 0);
  EXPECT_EQ(p.take_up.steps[1], 0);
  EXPECT_EQ(p.take_up.steps[2], -std::llround(5.700e-3 * kStepsPerMm));
  EXPECT_EQ(p.take_up.steps[3], 0);
  EXPECT_EQ(p.take_up.steps[4], -std::llround(7.18e-3 * kStepsPerMm));
  EXPECT_EQ(p.take_up.steps[5], 0);  // last direction unknown: no take-up
  const MoveSample half = sample(p, p.take_up.duration_s / 2);
  EXPECT_LT(half.motor_steps[2], double(p.legs[2].start_steps));
  EXPECT_EQ(half.motor_steps[0], double(p.legs[0].start_steps));
}

TEST(Backlash, NoTakeUpWhenDirectionsAgreeOrAreUnknown) {
  PlanRequest same;
  same.backlash.last_direction = {1, 1, 1, 1, 1, 1};
  const PlanResult a = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg({0, 0, 1, 0, 0, 0}), same);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a.plan.take_up.duration_s, 0);
  const PlanResult b = plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg({0, 0, 1, 0, 0, 0}));
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b.plan.take_up.duration_s, 0);
  EXPECT_EQ(a.plan.duration_s, b.plan.duration_s);
}

TEST(Backlash, MotorOffsetsAreKept) {
  // A drive whose step counter stands 1000 steps off the encoder on leg 2.
  const kin::Pose from = kin::pose_from_mm_deg({0, 0, 2, 0, 0, 0});
  const PlanResult plain = plan_move(m3(), from, kin::Pose{});
  ASSERT_TRUE(plain.ok());
  PlanRequest request;
  LegSteps start{};
  for (int i = 0; i < 6; ++i) start[i] = plain.plan.legs[i].start_steps;
  start[1] += 1000;
  request.motor_start_steps = start;
  const PlanResult r = plan_move(m3(), from, kin::Pose{}, request);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.plan.legs[1].start_steps, plain.plan.legs[1].start_steps + 1000);
  EXPECT_EQ(r.plan.legs[1].end_steps, plain.plan.legs[1].end_steps + 1000);
  EXPECT_EQ(r.plan.legs[1].end_counts, plain.plan.legs[1].end_counts);  // the leg itself ends in the same place
  EXPECT_EQ(r.plan.cam_moves[0].motor_steps.back()[1], plain.plan.cam_moves[0].motor_steps.back()[1] + 1000);
}

TEST(Backlash, LegThatTurnsRoundWithinTheMove) {
  // A lateral move with the z that brings leg 2 back to its start length: its length
  // is convex along the line, so it shortens first and lengthens after.
  const auto& g = m3().geometry;
  const auto leg2_change = [&](double zz) {
    return kin::leg_deltas(g, kin::pose_from_mm_deg({4, 0, zz, 0, 0, 0}))[1] -
           kin::leg_deltas(g, kin::pose_from_mm_deg({-4, 0, 0, 0, 0, 0}))[1];
  };
  double lo = -2, hi = 2;
  for (int k = 0; k < 100; ++k) {
    const double mid = (lo + hi) / 2;
    (leg2_change(mid) > 0 ? hi : lo) = mid;
  }
  const double zz = (lo + hi) / 2 + 0.02;  // ends a little longer than it starts
  PlanRequest request;
  request.backlash.last_direction = {0, 1, 0, 0, 0, 0};
  const PlanResult r =
      plan_move(m3(), kin::pose_from_mm_deg({-4, 0, 0, 0, 0, 0}), kin::pose_from_mm_deg({4, 0, zz, 0, 0, 0}), request);
  ASSERT_TRUE(r.ok());
  const LegMotion& leg = r.plan.legs[1];
  EXPECT_EQ(leg.start_direction, -1);
  EXPECT_EQ(leg.end_direction, 1);
  ASSERT_EQ(leg.reversals_s.size(), 1u);
  EXPECT_GT(leg.reversals_s[0], 0.2);
  EXPECT_LT(leg.reversals_s[0], 0.8);
  // Check the turning point against the inverse kinematics: the leg is lowest there.
  const kin::Pose a = r.plan.from, b = r.plan.to;
  const auto leg2 = [&](double s) {
    return kin::leg_deltas(g, kin::Pose::from_vector(a.vector() + s * (b.vector() - a.vector())))[1];
  };
  const double s = leg.reversals_s[0];
  EXPECT_LT(leg2(s), leg2(s - 0.01));
  EXPECT_LT(leg2(s), leg2(s + 0.01));
  EXPECT_EQ(r.plan.take_up.steps[1], -std::llround(5.073e-3 * kStepsPerMm));
  EXPECT_EQ(r.plan.end_directions[1], 1);
}

}  // namespace
}  // namespace hexapod::motion
