#include "hexapod/kinematics/inverse.hpp"

#include <gtest/gtest.h>

#include "test_support.hpp"

namespace hexapod::kin {
namespace {

struct Reference {
  std::array<double, 6> pose_mm_deg;
  std::array<double, 6> deltas_mm;  // leg length minus 754 mm, from the M3 spec
};

// Computed independently of this project (../shared/spec/m3-hexapod.md).
const Reference kReferences[] = {
    {{4, 0, 0, 0, 0, 0}, {1.102670619, 0.202995205, -0.888588603, 0.909794595, -0.184798524, -1.083508498}},
    {{0, 0, 4, 0, 0, 0}, {3.826794971, 3.825551150, 3.827556886, 3.827556886, 3.825551150, 3.826794971}},
    {{0, 0, 0, 0, 1.5, 0}, {-5.628404472, -3.048659409, 8.657116807, 8.657116807, -3.048659409, -5.628404472}},
    {{0, 0, 0, 0, 0, 1.5}, {2.365084888, -2.296448999, 2.365819421, -2.294477249, 2.363761738, -2.295270904}},
};

TEST(Inverse, ReproducesTheSpecReferenceValues) {
  const Geometry& g = test::m3().geometry;
  for (const auto& ref : kReferences) {
    const LegVector deltas = leg_deltas(g, pose_from_mm_deg(ref.pose_mm_deg));
    for (int i = 0; i < kLegs; ++i) {
      // The reference is given to 1e-9 mm; half a unit of its last digit is the bound.
      EXPECT_NEAR(deltas[i], ref.deltas_mm[i], 0.6e-9) << "leg " << i + 1;
    }
  }
}

TEST(Inverse, HomeGivesTheRoundedJointOffsets) {
  // The joint coordinates are rounded to 10 um, so home is a fraction of a um short
  // of 754 mm (spec: 0.24, 1.49, -0.53, -0.53, 1.49, 0.24 um).
  const LegVector deltas = leg_deltas(test::m3().geometry, Pose{});
  const double expected_um[6] = {-0.24, -1.49, 0.53, 0.53, -1.49, -0.24};
  for (int i = 0; i < kLegs; ++i) EXPECT_NEAR(deltas[i] * 1e3, expected_um[i], 0.006) << "leg " << i + 1;
}

TEST(Inverse, PivotRotatesAboutTheGivenPoint) {
  // Rotating about a pivot c equals rotating about the origin and translating by (I - R) c.
  const Geometry& g = test::m3().geometry;
  const Vec3 pivot(12.0, -30.0, 55.0);
  const Pose rotated{0.3, -0.2, 1.1, 0.01, -0.02, 0.015};
  const Mat3 r = rotation_matrix(rotated.theta, rotated.phi, rotated.psi);
  const Vec3 shift = (Mat3::Identity() - r) * pivot;
  const Pose equivalent{rotated.x + shift.x(), rotated.y + shift.y(), rotated.z + shift.z(),
                        rotated.theta, rotated.phi, rotated.psi};
  const LegVector a = leg_lengths(g, rotated, pivot);
  const LegVector b = leg_lengths(g, equivalent);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-10);
}

}  // namespace
}  // namespace hexapod::kin
