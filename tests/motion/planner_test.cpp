// plan_move on the thesis' moves, random moves across the workspace, and refusals.
#include <gtest/gtest.h>

#include <random>

#include "hexapod/motion/controller_limits.hpp"
#include "plan_checks.hpp"

namespace hexapod::motion {
namespace {

using test::dense_check;
using test::expect_valid_plan;
using test::m3;

PlanResult plan_to(const std::array<double, 6>& to_mm_deg, const PlanRequest& request = {}) {
  return plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg(to_mm_deg), request);
}

struct ThesisMove {
  const char* name;
  std::array<double, 6> to;
  double spec_bound_s;  // m3-hexapod.md, "Time-optimal lower bounds"
};

const ThesisMove kThesisMoves[] = {
    {"xyz 0.1 mm", {0.1, 0.1, 0.1, 0, 0, 0}, 0.52}, {"xyz 1 mm", {1, 1, 1, 0, 0, 0}, 1.97},
    {"z 4 mm", {0, 0, 4, 0, 0, 0}, 4.70},           {"x 4 mm", {4, 0, 0, 0, 0, 0}, 1.68},
    {"psi 1.5 deg", {0, 0, 0, 0, 0, 1.5}, 3.08},    {"theta 1.5 deg", {0, 0, 0, 1.5, 0, 0}, 9.63},
};

TEST(ThesisMoves, LowerBoundsMatchTheSpec) {
  for (const auto& m : kThesisMoves) {
    const PlanResult r = plan_to(m.to);
    ASSERT_TRUE(r.ok()) << m.name;
    EXPECT_NEAR(r.plan.lower_bound_s, m.spec_bound_s, 0.005) << m.name;
  }
}

TEST(ThesisMoves, WithinFivePercentOfTheBoundAndValid) {
  for (ProfileKind kind : {ProfileKind::trapezoid, ProfileKind::s_curve}) {
    for (const auto& m : kThesisMoves) {
      PlanRequest request;
      request.profile = kind;
      const PlanResult r = plan_to(m.to, request);
      ASSERT_TRUE(r.ok()) << m.name;
      const MovePlan& p = r.plan;
      EXPECT_LE(p.duration_s, 1.05 * p.lower_bound_s) << m.name << " " << to_string(kind);
      EXPECT_EQ(p.cam_moves.size(), 1u) << m.name;
      EXPECT_EQ(p.take_up.duration_s, 0) << m.name;
      SCOPED_TRACE(m.name);
      expect_valid_plan(m3(), p, request);
    }
  }
}

TEST(ThesisMoves, AtLeastOneLimitIsReached) {
  // Time-optimal within the trapezoid family: the limiting leg is at its limit.
  const PlanResult r = plan_to({0, 0, 4, 0, 0, 0});
  ASSERT_TRUE(r.ok());
  const LegMotion& leg = r.plan.legs[r.plan.limiting_leg];
  EXPECT_EQ(r.plan.limiting_quantity, "speed");
  EXPECT_GT(leg.max_speed, 0.9 * 0.995);
  const test::DenseResult d = dense_check(m3(), r.plan, 4000);
  EXPECT_GT(d.max_speed, 0.9 * 0.995);
  EXPECT_GT(d.max_acceleration, 2.0 * 0.99);
}

TEST(GalilForm, TableAndMasterIntegersAreConsistent) {
  for (const auto& m : kThesisMoves) {
    const PlanResult r = plan_to(m.to);
    ASSERT_TRUE(r.ok());
    for (const CamMove& cam : r.plan.cam_moves) {
      EXPECT_GE(cam.segments, 1);
      EXPECT_LE(cam.segments, galil::kMaxCamSegments);
      EXPECT_EQ(cam.motor_steps.size(), std::size_t(cam.segments + 1));
      EXPECT_EQ(cam.encoder_counts.size(), std::size_t(cam.segments + 1));
      EXPECT_GE(cam.interval_counts, 1);
      EXPECT_LE(cam.interval_counts, galil::kMaxCamInterval);
      const MasterProfile& master = cam.master;
      EXPECT_EQ(master.distance_counts, cam.interval_counts * cam.segments);
      EXPECT_EQ(master.speed % galil::kSpeedResolution, 0);
      EXPECT_EQ(master.acceleration % galil::kAccelerationResolution, 0);
      EXPECT_EQ(master.deceleration % galil::kAccelerationResolution, 0);
      EXPECT_GT(master.speed, 0);
      // The profile is the one the integers produce.
      const Profile from_integers = trapezoid_profile(double(master.distance_counts), double(master.speed),
                                                      double(master.acceleration), double(master.deceleration));
      EXPECT_NEAR(master.profile.duration(), from_integers.duration(), 1e-12);
      EXPECT_NEAR(cam.duration_s, master.profile.duration(), 1e-12);
      // Table entries follow the encoder scale: 20 steps per count on the M3.
      for (int k = 0; k <= cam.segments; ++k) {
        for (int i = 0; i < 6; ++i) {
          EXPECT_NEAR(double(cam.motor_steps[k][i]) / 20.0, double(cam.encoder_counts[k][i]), 0.6);
        }
      }
    }
  }
}

TEST(Tolerance, SegmentCountFollowsTheTolerance) {
  PlanRequest loose;
  loose.tolerance = {1e-5, 1e-8};  // 10 nm, 10 nrad
  PlanRequest tight;
  tight.tolerance = {2e-7, 2e-10};
  const PlanResult a = plan_to({4, 0, 0, 0, 0, 0}, loose);
  const PlanResult b = plan_to({4, 0, 0, 0, 0, 0});
  const PlanResult c = plan_to({4, 0, 0, 0, 0, 0}, tight);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_LT(a.plan.segments, b.plan.segments);
  EXPECT_LT(b.plan.segments, c.plan.segments);
  // Interpolation error falls with the square of the segment count: 1/sqrt(10) fewer.
  EXPECT_NEAR(double(a.plan.segments) / b.plan.segments, 1 / std::sqrt(10.0), 0.1);
  expect_valid_plan(m3(), c.plan, tight, 4000);
}

TEST(Tolerance, MinimumSegmentsForcesAFullTable) {
  PlanRequest request;
  request.min_segments = 256;
  const PlanResult r = plan_to({0, 0, 4, 0, 0, 0}, request);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.plan.segments, 256);
  EXPECT_LT(r.plan.interpolation_deviation.translation_mm, 0.01e-6);
}

TEST(Tolerance, SplitsIntoConsecutiveCamMovesWhenOneTableIsNotEnough) {
  PlanRequest request;
  request.max_segments = 64;  // psi 1.5 deg needs about 100 at 1 nm / 1 nrad
  const PlanResult r = plan_to({0, 0, 0, 0, 0, 1.5}, request);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r.plan.cam_moves.size(), 2u);
  EXPECT_DOUBLE_EQ(r.plan.cam_moves[0].s_begin, 0);
  EXPECT_DOUBLE_EQ(r.plan.cam_moves[0].s_end, r.plan.cam_moves[1].s_begin);
  EXPECT_DOUBLE_EQ(r.plan.cam_moves[1].s_end, 1);
  EXPECT_NEAR(r.plan.cam_moves[1].start_time_s,
              r.plan.cam_moves[0].start_time_s + r.plan.cam_moves[0].duration_s, 1e-12);
  // The second table starts where the first ends.
  EXPECT_EQ(r.plan.cam_moves[0].motor_steps.back(), r.plan.cam_moves[1].motor_steps.front());
  for (const CamMove& cam : r.plan.cam_moves) EXPECT_LE(cam.segments, 64);
  expect_valid_plan(m3(), r.plan, request, 6000);

  request.max_cam_moves = 1;
  const PlanResult refused = plan_to({0, 0, 0, 0, 0, 1.5}, request);
  EXPECT_EQ(refused.status, PlanStatus::tolerance_unreachable);
  ASSERT_EQ(refused.reasons.size(), 1u);
  EXPECT_EQ(refused.reasons[0].problem, Problem::tolerance_not_met);
  EXPECT_NE(refused.reasons[0].text.find("segments"), std::string::npos);
}

TEST(Limits, LowerUserLimitsAreRespected) {
  PlanRequest request;
  request.max_leg_speed = 0.3;
  request.max_leg_acceleration = 0.5;
  const PlanResult slow = plan_to({1, 1, 1, 0, 0, 0}, request);
  const PlanResult fast = plan_to({1, 1, 1, 0, 0, 0});
  ASSERT_TRUE(slow.ok() && fast.ok());
  EXPECT_GT(slow.plan.duration_s, 2 * fast.plan.duration_s);
  EXPECT_LE(slow.plan.duration_s, 1.05 * slow.plan.lower_bound_s);
  expect_valid_plan(m3(), slow.plan, request, 4000);
}

TEST(Pivot, RotationAboutAMirrorCentre) {
  PlanRequest request;
  request.pivot = kin::Vec3(0, 0, 120);
  const PlanResult r = plan_to({0, 0, 0, 0.5, 0.5, 0}, request);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.plan.pivot, kin::Vec3(0, 0, 120));
  expect_valid_plan(m3(), r.plan, request, 4000);
}

TEST(NullMove, IsAnEmptyPlan) {
  const kin::Pose here = kin::pose_from_mm_deg({1, 2, 3, 0.1, 0.2, 0.3});
  PlanRequest request;
  request.backlash.last_direction = {1, -1, 1, -1, 1, -1};
  const PlanResult r = plan_move(m3(), here, here, request);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r.plan.null_move());
  EXPECT_EQ(r.plan.duration_s, 0);
  EXPECT_EQ(r.plan.end_directions, request.backlash.last_direction);
  const MoveSample s = sample(r.plan, 0.5);
  EXPECT_EQ(s.reference_pose, here);
  EXPECT_EQ(s.motor_steps[0], double(r.plan.legs[0].start_steps));
}

// Seeded random moves across the workspace: each is either refused with reasons or valid.
TEST(RandomMoves, AcrossTheWorkspace) {
  std::mt19937_64 rng(20240607);
  std::uniform_real_distribution<double> x(-9, 9), y(-4.5, 4.5), z(-35, 35), angle(-1.8, 1.8);
  const auto random_pose = [&] { return kin::pose_from_mm_deg({x(rng), y(rng), z(rng), angle(rng), angle(rng), angle(rng)}); };
  const int cases = 40;
  int planned = 0;
  for (int c = 0; c < cases; ++c) {
    const kin::Pose from = random_pose(), to = random_pose();
    PlanRequest request;
    request.profile = c % 3 == 2 ? ProfileKind::s_curve : ProfileKind::trapezoid;
    request.mode = c % 4 == 3 ? ExecutionMode::pvt : ExecutionMode::ecam;
    const PlanResult r = plan_move(m3(), from, to, request);
    if (!r.ok()) {
      EXPECT_EQ(r.status, PlanStatus::unreachable) << c;
      ASSERT_FALSE(r.reasons.empty()) << c;
      for (const Reason& reason : r.reasons) EXPECT_FALSE(reason.text.empty());
      continue;
    }
    ++planned;
    SCOPED_TRACE(c);
    EXPECT_LE(r.plan.duration_s, 1.3 * r.plan.lower_bound_s + 0.2) << c;
    expect_valid_plan(m3(), r.plan, request, 3000);
  }
  EXPECT_GE(planned, cases / 2);
}

TEST(Refusals, StartOutsideTheWorkspace) {
  const PlanResult r = plan_move(m3(), kin::pose_from_mm_deg({11, 0, 0, 0, 0, 0}), kin::Pose{});
  EXPECT_EQ(r.status, PlanStatus::unreachable);
  ASSERT_EQ(r.reasons.size(), 1u);
  const Reason& reason = r.reasons[0];
  EXPECT_EQ(reason.problem, Problem::axis_range);
  EXPECT_EQ(reason.where, Where::start);
  EXPECT_EQ(reason.index, 0);
  EXPECT_DOUBLE_EQ(reason.value, 11);
  EXPECT_DOUBLE_EQ(reason.limit, 10);
  EXPECT_NE(reason.text.find("start"), std::string::npos);
}

TEST(Refusals, EndBeyondAStrokeNamesEveryLegAndAxis) {
  // The spec's example: (10, 5, 40 mm, 2, 2, 2 deg) needs about +52 mm on leg 4.
  const PlanResult r = plan_to({10, 5, 40, 2.5, 2, 2});
  EXPECT_EQ(r.status, PlanStatus::unreachable);
  bool leg4 = false, theta = false;
  for (const Reason& reason : r.reasons) {
    EXPECT_EQ(reason.where, Where::end) << reason.text;
    if (reason.problem == Problem::leg_stroke && reason.index == 3) {
      leg4 = true;
      EXPECT_GT(reason.value, 47.3);
      EXPECT_DOUBLE_EQ(reason.limit, 47.3);
    }
    if (reason.problem == Problem::axis_range && reason.index == 3) theta = true;
  }
  EXPECT_TRUE(leg4);
  EXPECT_TRUE(theta);
}

TEST(Refusals, PathThatDipsBelowAStrokeBetweenValidEnds) {
  // Along a translation a leg's length is convex: a lateral move with the z that
  // gives leg 2 the same length at both ends takes it lower in between. With its
  // stroke minimum just below the ends, the path crosses it and the ends do not.
  const auto& g = m3().geometry;
  const kin::Pose from = kin::pose_from_mm_deg({-4, 0, 0, 0, 0, 0});
  const auto leg2_change = [&](double zz) {
    return kin::leg_deltas(g, kin::pose_from_mm_deg({4, 0, zz, 0, 0, 0}))[1] - kin::leg_deltas(g, from)[1];
  };
  double lo = -2, hi = 2;
  for (int k = 0; k < 100; ++k) {
    const double mid = (lo + hi) / 2;
    (leg2_change(mid) > 0 ? hi : lo) = mid;
  }
  const kin::Pose to = kin::pose_from_mm_deg({4, 0, hi, 0, 0, 0});
  config::HexapodConfig narrow = m3();
  const double end_value = kin::leg_deltas(g, from)[1];
  narrow.geometry.stroke_min[1] = end_value - 1e-3;
  double dip = end_value;
  for (int k = 0; k <= 1000; ++k) {
    const kin::Pose p = kin::Pose::from_vector(from.vector() + k / 1000.0 * (to.vector() - from.vector()));
    dip = std::min(dip, kin::leg_deltas(g, p)[1]);
  }
  ASSERT_LT(dip, narrow.geometry.stroke_min[1]) << "the test move must dip below the stroke";
  const PlanResult r = plan_move(narrow, from, to);
  EXPECT_EQ(r.status, PlanStatus::unreachable);
  ASSERT_EQ(r.reasons.size(), 1u);
  const Reason& reason = r.reasons[0];
  EXPECT_EQ(reason.where, Where::path) << reason.text;
  EXPECT_EQ(reason.problem, Problem::leg_stroke);
  EXPECT_EQ(reason.index, 1);
  EXPECT_NEAR(reason.value, dip, 1e-7);
  EXPECT_DOUBLE_EQ(reason.limit, narrow.geometry.stroke_min[1]);
  EXPECT_GT(reason.s, 0.3);
  EXPECT_LT(reason.s, 0.7);
  EXPECT_NE(reason.text.find("leg 2"), std::string::npos) << reason.text;
}

TEST(Refusals, NonFiniteInputsAndLimitsAboveTheConfiguration) {
  PlanRequest request;
  request.max_leg_speed = 1.5;
  request.max_leg_acceleration = -1;
  const PlanResult r =
      plan_move(m3(), kin::Pose{}, kin::Pose{0, std::nan(""), 0, 0, 0, std::numeric_limits<double>::infinity()}, request);
  EXPECT_EQ(r.status, PlanStatus::invalid_request);
  int not_finite = 0, above = 0, invalid = 0;
  for (const Reason& reason : r.reasons) {
    EXPECT_EQ(reason.where, Where::request);
    not_finite += reason.problem == Problem::not_finite;
    above += reason.problem == Problem::limit_above_config;
    invalid += reason.problem == Problem::invalid_limit;
  }
  EXPECT_EQ(not_finite, 2);
  EXPECT_EQ(above, 1);
  EXPECT_EQ(invalid, 1);

  PlanRequest bad_tolerance;
  bad_tolerance.tolerance.translation_mm = 0;
  EXPECT_EQ(plan_to({1, 0, 0, 0, 0, 0}, bad_tolerance).status, PlanStatus::invalid_request);
  PlanRequest bad_segments;
  bad_segments.max_segments = 257;
  EXPECT_EQ(plan_to({1, 0, 0, 0, 0, 0}, bad_segments).status, PlanStatus::invalid_request);
}

}  // namespace
}  // namespace hexapod::motion
