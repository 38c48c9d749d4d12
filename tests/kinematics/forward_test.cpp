// Forward kinematics failure modes: leg sets no pose can make, singular geometries,
// invalid input and exhausted options all give a failure status, never a pose that
// claims to have converged.
#include "hexapod/kinematics/forward.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/jacobian.hpp"
#include "test_support.hpp"

namespace hexapod::kin {
namespace {

const Geometry& m3_geometry() { return test::m3().geometry; }

LegVector home_lengths() { return leg_lengths(m3_geometry(), Pose{}); }

double distance(const Vec3& a, const Vec3& b) { return (a - b).norm(); }

void expect_failure(const ForwardResult& r) {
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.status, ForwardStatus::converged);
  EXPECT_NE(r.status, ForwardStatus::invalid_input) << "the input itself was valid";
}

TEST(Forward, LegsTooShortToSpanTwoJointsFail) {
  // Plate joints 1 and 6 are 540 mm apart, base joints 1 and 6 only 127.9 mm: legs
  // 1 and 6 of 100 mm cannot bridge that (triangle inequality), whatever the pose.
  const Geometry& g = m3_geometry();
  const double plate_gap = distance(g.plate_joints[0], g.plate_joints[5]);
  const double base_gap = distance(g.base_joints[0], g.base_joints[5]);
  LegVector lengths = home_lengths();
  lengths[0] = lengths[5] = 100.0;
  ASSERT_GT(plate_gap, lengths[0] + lengths[5] + base_gap);
  for (const Pose& seed : {Pose{}, pose_from_mm_deg({5, -3, -30, 1, 1, -1})}) {
    const ForwardResult r = forward(g, lengths, seed);
    expect_failure(r);
    EXPECT_GT(r.residual, ForwardOptions{}.tolerance);
  }
}

TEST(Forward, OneLegFarTooLongFails) {
  // |l_1 - l_2| <= |b_1 - b_2| + |p_1 - p_2| for every pose; 3000 mm against 754 mm breaks it.
  const Geometry& g = m3_geometry();
  LegVector lengths = home_lengths();
  lengths[0] = 3000.0;
  ASSERT_GT(lengths[0] - lengths[1],
            distance(g.base_joints[0], g.base_joints[1]) + distance(g.plate_joints[0], g.plate_joints[1]));
  expect_failure(forward(g, lengths, Pose{}));
}

TEST(Forward, OneLegFarTooShortFails) {
  const Geometry& g = m3_geometry();
  LegVector lengths = home_lengths();
  lengths[3] = 10.0;
  ASSERT_GT(lengths[2] - lengths[3],
            distance(g.base_joints[2], g.base_joints[3]) + distance(g.plate_joints[2], g.plate_joints[3]));
  expect_failure(forward(g, lengths, Pose{}));
}

TEST(Forward, AnswerBeyondTheDivergenceBoundIsDivergence) {
  // Ten-metre legs hold the plate about 10 m up: a pose, but far outside the
  // 500 mm bound of the options, so Newton reports divergence instead of going there.
  const ForwardResult r = forward(m3_geometry(), LegVector::Constant(10000.0), Pose{});
  EXPECT_EQ(r.status, ForwardStatus::diverged);
}

TEST(Forward, SeedOutsideTheBoundsIsDivergence) {
  EXPECT_EQ(forward(m3_geometry(), home_lengths(), Pose{0, 0, 600, 0, 0, 0}).status, ForwardStatus::diverged);
  EXPECT_EQ(forward(m3_geometry(), home_lengths(), Pose{0, 0, 0, 2.0, 0, 0}).status, ForwardStatus::diverged);
  EXPECT_EQ(forward(m3_geometry(), home_lengths(), Pose{std::nan(""), 0, 0, 0, 0, 0}).status, ForwardStatus::diverged);
}

TEST(Forward, InvalidLengthsAreInvalidInput) {
  for (double bad : {0.0, -754.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    LegVector lengths = home_lengths();
    lengths[2] = bad;
    const ForwardResult r = forward(m3_geometry(), lengths, Pose{});
    EXPECT_EQ(r.status, ForwardStatus::invalid_input) << bad;
    EXPECT_FALSE(r.ok());
  }
}

TEST(Forward, IterationCapIsReportedWithTheResidual) {
  const Pose far = pose_from_mm_deg({9, -4, 35, 1.5, -1.5, 1.5});
  ForwardOptions one_step;
  one_step.max_iterations = 1;
  const ForwardResult r = forward(m3_geometry(), leg_lengths(m3_geometry(), far), Pose{}, Vec3::Zero(), one_step);
  EXPECT_EQ(r.status, ForwardStatus::max_iterations);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_GT(r.residual, one_step.tolerance);
  // The residual is the truth about the returned iterate.
  EXPECT_DOUBLE_EQ(r.residual, (leg_lengths(m3_geometry(), r.pose) - leg_lengths(m3_geometry(), far)).cwiseAbs().maxCoeff());
}

TEST(Forward, ExactSeedConvergesWithoutAStep) {
  const Pose p = pose_from_mm_deg({1, 2, 3, 0.1, 0.2, 0.3});
  const ForwardResult r = forward(m3_geometry(), leg_lengths(m3_geometry(), p), p);
  EXPECT_TRUE(r.ok());
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.pose, p);
}

TEST(Forward, ConvergedMeansTheLegsFitAndAnythingElseSaysSo) {
  // Random leg sets across (and beyond) the stroke: whatever the status, "converged"
  // must mean the returned pose reproduces the lengths, checked here by inverse
  // kinematics, and a failure must carry a residual above the tolerance or a reason.
  const Geometry& g = m3_geometry();
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> delta(-120.0, 120.0);
  int converged = 0, failed = 0;
  for (int n = 0; n < 3000; ++n) {
    LegVector deltas;
    for (int i = 0; i < kLegs; ++i) deltas[i] = delta(rng);
    const ForwardResult r = forward_from_deltas(g, deltas, Pose{});
    if (r.ok()) {
      ++converged;
      ASSERT_LE((leg_deltas(g, r.pose) - deltas).cwiseAbs().maxCoeff(), ForwardOptions{}.tolerance);
    } else {
      ++failed;
      if (r.status == ForwardStatus::max_iterations) {
        ASSERT_GT(r.residual, ForwardOptions{}.tolerance);
      }
    }
  }
  EXPECT_GT(converged, 0);
  EXPECT_GT(failed, 0);
  std::printf("random leg sets: %d converged, %d failed\n", converged, failed);
}

Geometry with_plate_joints(std::array<Vec3, kLegs> plate) {
  Geometry g = m3_geometry();
  g.plate_joints = plate;
  return g;
}

TEST(Forward, CollinearPlateJointsAreSingular) {
  // Six plate joints on one line: turning the plate about that line moves no leg.
  const Geometry g = with_plate_joints({Vec3(-300, 0, 0), Vec3(-180, 0, 0), Vec3(-60, 0, 0), Vec3(60, 0, 0),
                                        Vec3(180, 0, 0), Vec3(300, 0, 0)});
  const Pose p = pose_from_mm_deg({2, 1, 5, 0.5, 0.3, -0.4});
  const LegVector lengths = leg_lengths(g, p);
  for (const Pose& seed : {Pose{}, p}) {
    const ForwardResult r = forward(g, lengths, seed);
    EXPECT_EQ(r.status, ForwardStatus::singular) << to_string(r.status);
    EXPECT_FALSE(r.ok());
  }
  EXPECT_LT(scaled_reciprocal_condition(g, jacobian(g, p)), 1e-12);
}

TEST(Forward, AllPlateJointsAtOnePointAreSingular) {
  const Geometry g = with_plate_joints({Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(0, 0, 0),
                                        Vec3(0, 0, 0)});
  const ForwardResult r = forward(g, leg_lengths(g, pose_from_mm_deg({1, 1, 1, 0, 0, 0})), Pose{});
  EXPECT_EQ(r.status, ForwardStatus::singular) << to_string(r.status);
}

TEST(Forward, PlateCongruentWithTheBaseIsSingular) {
  // Plate joints on top of the base joints: at home every leg is vertical, so no leg
  // changes length to first order under x, y or psi.
  const Geometry g = with_plate_joints(m3_geometry().base_joints);
  for (const LegVector& lengths :
       {leg_lengths(g, Pose{}), leg_lengths(g, pose_from_mm_deg({0.5, -0.5, 3, 0.2, 0.1, 0.3}))}) {
    const ForwardResult r = forward(g, lengths, Pose{});
    EXPECT_EQ(r.status, ForwardStatus::singular) << to_string(r.status);
  }
}

TEST(Forward, ReciprocalConditionIsExactForKnownMatrices) {
  Geometry g = m3_geometry();
  g.characteristic_length = 1.0;
  Jacobian j = Jacobian::Identity();
  EXPECT_DOUBLE_EQ(scaled_reciprocal_condition(g, j), 1.0);
  j(0, 0) = 4.0;  // ||J||_1 = 4, ||J^-1||_1 = 1
  EXPECT_DOUBLE_EQ(scaled_reciprocal_condition(g, j), 0.25);
  j.row(1) = j.row(2);
  EXPECT_EQ(scaled_reciprocal_condition(g, j), 0.0);
}

TEST(Forward, StatusNames) {
  EXPECT_EQ(to_string(ForwardStatus::converged), "converged");
  EXPECT_EQ(to_string(ForwardStatus::max_iterations), "max_iterations");
  EXPECT_EQ(to_string(ForwardStatus::diverged), "diverged");
  EXPECT_EQ(to_string(ForwardStatus::singular), "singular");
  EXPECT_EQ(to_string(ForwardStatus::invalid_input), "invalid_input");
}

}  // namespace
}  // namespace hexapod::kin
