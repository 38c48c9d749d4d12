// The analytic Jacobian against central finite differences of the leg lengths, and the
// rotation matrix against a product of elementary rotations built independently.
#include "hexapod/kinematics/jacobian.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "hexapod/kinematics/inverse.hpp"
#include "pose_sampler.hpp"
#include "test_support.hpp"

namespace hexapod::kin {
namespace {

// Central differences with steps chosen so that truncation (h^2) and rounding
// (1e-13 mm / h) both stay below 1e-8 of the entries: 1e-3 mm and 1e-5 rad.
Jacobian finite_difference_jacobian(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  Jacobian j;
  for (int a = 0; a < 6; ++a) {
    const double h = is_angular(a) ? 1e-5 : 1e-3;
    PoseVector plus = pose.vector(), minus = pose.vector();
    plus[a] += h;
    minus[a] -= h;
    j.col(a) = (leg_lengths(g, Pose::from_vector(plus), pivot) - leg_lengths(g, Pose::from_vector(minus), pivot)) /
               (2 * h);
  }
  return j;
}

void expect_matches_finite_differences(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  const Jacobian analytic = jacobian(g, pose, pivot);
  const Jacobian numeric = finite_difference_jacobian(g, pose, pivot);
  for (int i = 0; i < kLegs; ++i) {
    for (int a = 0; a < 6; ++a) {
      // Translation entries are direction cosines (<= 1); rotation entries are lever
      // arms of a few hundred mm/rad.
      const double bound = is_angular(a) ? 2e-6 : 1e-9;
      ASSERT_NEAR(analytic(i, a), numeric(i, a), bound)
          << "leg " << i + 1 << ", " << kAxisNames[a] << ", pose " << pose.vector().transpose() << ", pivot "
          << pivot.transpose();
    }
  }
}

TEST(Jacobian, MatchesFiniteDifferencesOverTheWorkspace) {
  test::PoseSampler sampler(test::m3(), 11, Vec3::Zero());
  for (int n = 0; n < 3000; ++n) expect_matches_finite_differences(test::m3().geometry, sampler.next(), Vec3::Zero());
}

TEST(Jacobian, MatchesFiniteDifferencesAboutAPivot) {
  const Vec3 pivot(-25.0, 60.0, 180.0);
  test::PoseSampler sampler(test::m3(), 12, pivot);
  for (int n = 0; n < 3000; ++n) expect_matches_finite_differences(test::m3().geometry, sampler.next(), pivot);
}

// A generic platform, not planar, not symmetric, at large rotations: nothing in the
// Jacobian may lean on the M3's special shape.
TEST(Jacobian, MatchesFiniteDifferencesForAGenericGeometry) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> coord(-300, 300), angle(-0.5, 0.5), shift(-50, 50);
  Geometry g = test::m3().geometry;
  for (int i = 0; i < kLegs; ++i) {
    g.base_joints[i] = Vec3(coord(rng), coord(rng), 0.1 * coord(rng));
    g.plate_joints[i] = Vec3(coord(rng), coord(rng), 0.1 * coord(rng));
  }
  for (int n = 0; n < 500; ++n) {
    const Pose pose{shift(rng), shift(rng), shift(rng), angle(rng), angle(rng), angle(rng)};
    expect_matches_finite_differences(g, pose, Vec3(shift(rng), shift(rng), shift(rng)));
  }
}

TEST(Jacobian, LengthsAndJacobianAgreeWithTheSeparateFunctions) {
  const Geometry& g = test::m3().geometry;
  const Pose pose = pose_from_mm_deg({-4, 2, 17, 1.2, -0.7, 1.9});
  const Vec3 pivot(1, 2, 3);
  const LengthsAndJacobian both = lengths_and_jacobian(g, pose, pivot);
  EXPECT_EQ(both.lengths, leg_lengths(g, pose, pivot));
  EXPECT_EQ(both.jacobian, jacobian(g, pose, pivot));
}

Mat3 elementary_product(double theta, double phi, double psi) {
  using Eigen::AngleAxisd;
  return (AngleAxisd(psi, Vec3::UnitZ()) * AngleAxisd(theta, Vec3::UnitY()) * AngleAxisd(phi, Vec3::UnitX()))
      .toRotationMatrix();
}

TEST(Rotation, IsRzRyRxWithThetaAboutYPhiAboutXPsiAboutZ) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(-1.0, 1.0);
  for (int n = 0; n < 1000; ++n) {
    const double theta = angle(rng), phi = angle(rng), psi = angle(rng);
    EXPECT_LT((rotation_matrix(theta, phi, psi) - elementary_product(theta, phi, psi)).cwiseAbs().maxCoeff(), 1e-15);
  }
  // Each angle alone turns about its own axis: theta (roll) about y, phi (pitch)
  // about x, psi (yaw) about z; a positive angle turns counter-clockwise.
  const double a = 0.1;
  EXPECT_TRUE(rotation_matrix(a, 0, 0).isApprox(Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(), 1e-15));
  EXPECT_TRUE(rotation_matrix(0, a, 0).isApprox(Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(), 1e-15));
  EXPECT_TRUE(rotation_matrix(0, 0, a).isApprox(Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(), 1e-15));
}

TEST(Rotation, DerivativesMatchFiniteDifferences) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> angle(-1.0, 1.0);
  const double h = 1e-6;
  for (int n = 0; n < 1000; ++n) {
    const double t = angle(rng), f = angle(rng), p = angle(rng);
    const RotationDerivatives d = rotation_derivatives(t, f, p);
    EXPECT_LT((d.r - rotation_matrix(t, f, p)).cwiseAbs().maxCoeff(), 1e-15);
    const Mat3 dt = (rotation_matrix(t + h, f, p) - rotation_matrix(t - h, f, p)) / (2 * h);
    const Mat3 df = (rotation_matrix(t, f + h, p) - rotation_matrix(t, f - h, p)) / (2 * h);
    const Mat3 dp = (rotation_matrix(t, f, p + h) - rotation_matrix(t, f, p - h)) / (2 * h);
    EXPECT_LT((d.d_theta - dt).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((d.d_phi - df).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((d.d_psi - dp).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(ConditionNumber, IsOneForAnOrthonormalJacobianAndInfiniteForASingularOne) {
  Geometry g = test::m3().geometry;
  g.characteristic_length = 2.0;
  Jacobian j = Jacobian::Identity();
  j.rightCols<3>() *= 2.0;  // rotations in mm/rad, characteristic length 2 mm
  EXPECT_NEAR(normalized_condition_number(g, j), 1.0, 1e-12);
  j(4, 4) *= 10.0;
  EXPECT_NEAR(normalized_condition_number(g, j), 10.0, 1e-9);
  j.col(2).setZero();
  EXPECT_GT(normalized_condition_number(g, j), 1e7);
  j(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(normalized_condition_number(g, j), std::numeric_limits<double>::infinity());
}

TEST(ConditionNumber, M3IsWellConditionedAtHome) {
  const auto& c = test::m3();
  const double home = normalized_condition_number(c.geometry, jacobian(c.geometry, Pose{}));
  EXPECT_GT(home, 1.0);
  EXPECT_LT(home, c.workspace.max_condition_number);
  std::printf("M3 normalized condition number at home: %.6g\n", home);
}

}  // namespace
}  // namespace hexapod::kin
