// The straight-line path against the kinematics library and the spec's reference values.
#include <gtest/gtest.h>

#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/motion/path.hpp"
#include "test_support.hpp"

namespace hexapod::motion {
namespace {

TEST(Path, EndpointsMatchTheSpecReferenceLegs) {
  const auto& g = test::m3().geometry;
  // Spec table: (4, 0, 0, 0, 0, 0) and (0, 0, 0, 0, 0, 1.5 deg), leg length minus 754 mm.
  const StraightLinePath x(g, kin::Pose{}, kin::pose_from_mm_deg({4, 0, 0, 0, 0, 0}), kin::Vec3::Zero());
  const double x_ref[6] = {1.102670619, 0.202995205, -0.888588603, 0.909794595, -0.184798524, -1.083508498};
  const StraightLinePath psi(g, kin::Pose{}, kin::pose_from_mm_deg({0, 0, 0, 0, 0, 1.5}), kin::Vec3::Zero());
  const double psi_ref[6] = {2.365084888, -2.296448999, 2.365819421, -2.294477249, 2.363761738, -2.295270904};
  const kin::LegVector x_end = x.leg_positions(1), psi_end = psi.leg_positions(1);
  const kin::LegVector home = x.leg_positions(0);
  for (int i = 0; i < 6; ++i) {
    // The spec's values are lengths minus 754 mm; home itself is 754 mm minus up to 1.5 um.
    EXPECT_NEAR(x_end[i], x_ref[i], 2e-9) << i;
    EXPECT_NEAR(psi_end[i], psi_ref[i], 2e-9) << i;
    EXPECT_NEAR(home[i], 0, 2e-3) << i;
  }
}

TEST(Path, PoseIsLinearInS) {
  const auto& g = test::m3().geometry;
  const kin::Pose a = kin::pose_from_mm_deg({1, -2, 3, 0.5, -0.25, 1});
  const kin::Pose b = kin::pose_from_mm_deg({-3, 1, -5, -1, 1, 0.5});
  const StraightLinePath path(g, a, b, kin::Vec3(0, 0, 100));
  const kin::Pose mid = path.pose(0.25);
  EXPECT_NEAR(mid.x, 1 + 0.25 * (-4), 1e-15);
  EXPECT_NEAR(mid.psi, a.psi + 0.25 * (b.psi - a.psi), 1e-15);
  EXPECT_EQ(path.pose(0), a);
}

// Derivatives along s against finite differences of the kinematics library's inverse.
TEST(Path, DerivativesMatchFiniteDifferencesOfInverseKinematics) {
  const auto& g = test::m3().geometry;
  const kin::Vec3 pivot(10, -20, 150);
  const kin::Pose a = kin::pose_from_mm_deg({1, -2, 3, 0.5, -0.25, 1});
  const kin::Pose b = kin::pose_from_mm_deg({-3, 1, -5, -1.5, 1.5, -1.75});
  const StraightLinePath path(g, a, b, pivot);
  const auto legs = [&](double s) { return kin::leg_deltas(g, path.pose(s), pivot); };
  for (double s : {0.0, 0.3, 0.77, 1.0}) {
    const LegDerivatives d = path.derivatives(s);
    const double h = 1e-3;
    const kin::LegVector m2 = legs(s - 2 * h), m1 = legs(s - h), p0 = legs(s), p1 = legs(s + h), p2 = legs(s + 2 * h);
    const kin::LegVector first = (p1 - m1) / (2 * h);
    const kin::LegVector second = (p1 - 2 * p0 + m1) / (h * h);
    const kin::LegVector third = (p2 - 2 * p1 + 2 * m1 - m2) / (2 * h * h * h);
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(d.position[i], p0[i], 1e-12) << s << " leg " << i;
      EXPECT_NEAR(d.first[i], first[i], 1e-6) << s << " leg " << i;
      EXPECT_NEAR(d.second[i], second[i], 1e-5) << s << " leg " << i;
      EXPECT_NEAR(d.third[i], third[i], 1e-3 * (1 + std::abs(d.third[i]))) << s << " leg " << i;
    }
  }
}

TEST(Path, PureTranslationHasNoRotationTerms) {
  const auto& g = test::m3().geometry;
  const StraightLinePath path(g, kin::Pose{}, kin::pose_from_mm_deg({0, 0, 4, 0, 0, 0}), kin::Vec3::Zero());
  EXPECT_FALSE(path.rotates());
  const LegDerivatives d = path.derivatives(0.5);
  // A z move: each leg's l' = dz n_z, l'' = |dz|^2 (1 - n_z^2) / l, both positive.
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(d.first[i], 3.7);
    EXPECT_GT(d.second[i], 0);
    EXPECT_LT(d.second[i], 16.0 / 754);
  }
}

}  // namespace
}  // namespace hexapod::motion
