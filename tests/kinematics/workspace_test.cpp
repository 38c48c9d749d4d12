// Move validation: every reason names the leg or axis, the value and the limit.
#include "hexapod/kinematics/workspace.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "hexapod/kinematics/inverse.hpp"
#include "pose_sampler.hpp"
#include "test_support.hpp"

namespace hexapod::kin {
namespace {

using ::testing::HasSubstr;

const config::HexapodConfig& m3() { return test::m3(); }

PoseCheck check(const Pose& pose, const Geometry& g = m3().geometry) {
  return check_pose(g, m3().workspace, pose, m3().pivot);
}

std::vector<Reason> of_kind(const PoseCheck& c, Violation v) {
  std::vector<Reason> out;
  for (const Reason& r : c.reasons)
    if (r.violation == v) out.push_back(r);
  return out;
}

// Six significant digits, as the reason texts print numbers.
std::string fmt_value(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

// Leg vector from the spec's formula, written out here without the library:
// P_i = T + Rz(psi) Ry(theta) Rx(phi) p_i - b_i, T = (x, y, z + h).
Vec3 spec_leg_vector(const Geometry& g, int leg, const std::array<double, 6>& mm_deg) {
  const double to_rad = std::acos(-1.0) / 180.0;
  const Mat3 r = (Eigen::AngleAxisd(mm_deg[5] * to_rad, Vec3::UnitZ()) *
                  Eigen::AngleAxisd(mm_deg[3] * to_rad, Vec3::UnitY()) *
                  Eigen::AngleAxisd(mm_deg[4] * to_rad, Vec3::UnitX()))
                     .toRotationMatrix();
  return Vec3(mm_deg[0], mm_deg[1], mm_deg[2] + g.home_height) + r * g.plate_joints[leg] - g.base_joints[leg];
}

TEST(CheckPose, HomeIsReachable) {
  const PoseCheck c = check(Pose{});
  EXPECT_TRUE(c.reachable);
  EXPECT_TRUE(c.reasons.empty());
  EXPECT_LT(c.condition_number, m3().workspace.max_condition_number);
  EXPECT_LT(c.leg_deltas.cwiseAbs().maxCoeff(), 2e-3);
}

TEST(CheckPose, AxisRangeNamesTheAxisValueAndLimit) {
  const PoseCheck c = check(pose_from_mm_deg({10.5, 0, 0, 0, 0, 0}));
  EXPECT_FALSE(c.reachable);
  ASSERT_EQ(c.reasons.size(), 1u);
  const Reason& r = c.reasons[0];
  EXPECT_EQ(r.violation, Violation::axis_range);
  EXPECT_EQ(r.index, 0);
  EXPECT_DOUBLE_EQ(r.value, 10.5);
  EXPECT_DOUBLE_EQ(r.limit, 10.0);
  EXPECT_EQ(r.unit, "mm");
  EXPECT_EQ(r.text, "x = 10.5 mm is above the maximum 10 mm");
}

TEST(CheckPose, AngularAxisRangeIsReportedInDegrees) {
  const PoseCheck c = check(pose_from_mm_deg({0, 0, 0, 0, -2.5, 0}));
  const auto reasons = of_kind(c, Violation::axis_range);
  ASSERT_EQ(reasons.size(), 1u);
  EXPECT_EQ(reasons[0].index, static_cast<int>(Axis::phi));
  EXPECT_NEAR(reasons[0].value, -2.5, 1e-12);
  EXPECT_NEAR(reasons[0].limit, -2.0, 1e-12);
  EXPECT_EQ(reasons[0].unit, "deg");
  EXPECT_EQ(reasons[0].text, "phi = -2.5 deg is below the minimum -2 deg");
}

TEST(CheckPose, EveryReasonIsListed) {
  const PoseCheck c = check(pose_from_mm_deg({-11, 6, 0, 3, 0, 0}));
  const auto reasons = of_kind(c, Violation::axis_range);
  ASSERT_EQ(reasons.size(), 3u);
  EXPECT_EQ(reasons[0].index, 0);
  EXPECT_EQ(reasons[1].index, 1);
  EXPECT_EQ(reasons[2].index, 3);
}

TEST(CheckPose, SpecCornerNeedsAbout52MmOnLeg4) {
  // The spec: (10, 5, 40 mm, 2, 2, 2 deg) is inside every axis range but needs
  // about +52 mm on leg 4, beyond its stroke.
  const std::array<double, 6> corner = {10, 5, 40, 2, 2, 2};
  const Geometry& g = m3().geometry;
  const double expected = spec_leg_vector(g, 3, corner).norm() - g.length_at_zero[3];
  ASSERT_NEAR(expected, 52.0, 1.0);
  const PoseCheck c = check(pose_from_mm_deg(corner));
  EXPECT_FALSE(c.reachable);
  EXPECT_TRUE(of_kind(c, Violation::axis_range).empty());
  const auto strokes = of_kind(c, Violation::leg_stroke);
  const auto leg4 = std::find_if(strokes.begin(), strokes.end(), [](const Reason& r) { return r.index == 3; });
  ASSERT_NE(leg4, strokes.end());
  EXPECT_NEAR(leg4->value, expected, 1e-9);
  EXPECT_EQ(leg4->limit, g.stroke_max[3]);
  EXPECT_EQ(leg4->unit, "mm");
  EXPECT_THAT(leg4->text, HasSubstr("leg 4"));
  EXPECT_THAT(leg4->text, HasSubstr(fmt_value(expected)));
  EXPECT_THAT(leg4->text, HasSubstr("stroke maximum 47.3 mm"));
  // The other legs are judged independently by the same formula.
  for (int i = 0; i < kLegs; ++i) {
    const double d = spec_leg_vector(g, i, corner).norm() - g.length_at_zero[i];
    const bool outside = d > g.stroke_max[i] || d < g.stroke_min[i];
    const bool reported = std::any_of(strokes.begin(), strokes.end(), [i](const Reason& r) { return r.index == i; });
    EXPECT_EQ(outside, reported) << "leg " << i + 1 << " delta " << d;
    EXPECT_NEAR(c.leg_deltas[i], d, 1e-9);
  }
}

TEST(CheckPose, StrokeMinimumIsReported) {
  const PoseCheck c = check(pose_from_mm_deg({-10, -5, -40, -2, -2, -2}));
  const auto strokes = of_kind(c, Violation::leg_stroke);
  ASSERT_FALSE(strokes.empty());
  for (const Reason& r : strokes) {
    EXPECT_LT(r.value, r.limit);
    EXPECT_EQ(r.limit, m3().geometry.stroke_min[r.index]);
    EXPECT_THAT(r.text, HasSubstr("below the stroke minimum"));
  }
}

// The angle between a leg and the vertical, independently of the library.
double spec_tilt_deg(const Geometry& g, int leg, const std::array<double, 6>& mm_deg) {
  const Vec3 v = spec_leg_vector(g, leg, mm_deg);
  return std::atan2(std::hypot(v.x(), v.y()), v.z()) * 180.0 / std::acos(-1.0);
}

TEST(CheckPose, BaseJointConeIsChecked) {
  // At home the M3's legs lean about 17 deg from the vertical.
  Geometry g = m3().geometry;
  const std::array<double, 6> home = {0, 0, 0, 0, 0, 0};
  const double tilt = spec_tilt_deg(g, 0, home);
  ASSERT_NEAR(tilt, 17.0, 0.1);
  g.base_cone_half_angle = deg_to_rad(18.0);
  EXPECT_TRUE(check(Pose{}, g).reachable);

  g.base_cone_half_angle = deg_to_rad(16.5);
  const PoseCheck c = check(Pose{}, g);
  const auto cones = of_kind(c, Violation::joint_angle);
  ASSERT_EQ(cones.size(), 6u);
  for (int i = 0; i < kLegs; ++i) {
    EXPECT_EQ(cones[i].index, i);
    EXPECT_NEAR(cones[i].value, spec_tilt_deg(g, i, home), 1e-9);
    EXPECT_NEAR(cones[i].limit, 16.5, 1e-12);
    EXPECT_EQ(cones[i].unit, "deg");
    EXPECT_THAT(cones[i].text, HasSubstr("leg " + std::to_string(i + 1) + " base joint angle"));
  }
}

TEST(CheckPose, PlateJointConeFollowsThePlate) {
  // Tilting the plate by phi changes the angle between each leg and the plate's
  // normal, not the angle to the vertical: the plate cone must see it.
  Geometry g = m3().geometry;
  const std::array<double, 6> pose = {0, 0, 0, 0, 2, 0};
  const double to_rad = std::acos(-1.0) / 180.0;
  const Mat3 r = rotation_matrix(0, 2 * to_rad, 0);
  double largest = 0;
  int worst_leg = -1;
  for (int i = 0; i < kLegs; ++i) {
    const Vec3 plate_normal_down = r * -Vec3::UnitZ();
    const Vec3 towards_base = -spec_leg_vector(g, i, pose).normalized();
    const double angle = std::acos(towards_base.dot(plate_normal_down)) / to_rad;
    if (angle > largest) largest = angle, worst_leg = i;
  }
  g.plate_cone_half_angle = deg_to_rad(largest - 0.01);
  const auto cones = of_kind(check(pose_from_mm_deg(pose), g), Violation::joint_angle);
  ASSERT_GE(cones.size(), 1u);
  bool found = false;
  for (const Reason& c : cones) {
    EXPECT_THAT(c.text, HasSubstr("plate joint angle"));
    if (c.index == worst_leg) {
      found = true;
      EXPECT_NEAR(c.value, largest, 1e-9);
    }
  }
  EXPECT_TRUE(found);
}

TEST(CheckPose, SingularGeometryIsReported) {
  Geometry g = m3().geometry;
  g.plate_joints = g.base_joints;  // every leg vertical at home: x, y and psi are free
  const PoseCheck c = check(Pose{}, g);
  const auto singular = of_kind(c, Violation::singularity);
  ASSERT_EQ(singular.size(), 1u);
  EXPECT_FALSE(c.reachable);
  EXPECT_GT(singular[0].value, 1e7);
  EXPECT_EQ(singular[0].limit, m3().workspace.max_condition_number);
  EXPECT_THAT(singular[0].text, HasSubstr("singularity"));
}

TEST(CheckPose, ConditionBoundIsConfigurable) {
  WorkspaceLimits strict = m3().workspace;
  strict.max_condition_number = 1.0;  // no real platform is perfectly isotropic
  const PoseCheck c = check_pose(m3().geometry, strict, Pose{});
  const auto singular = of_kind(c, Violation::singularity);
  ASSERT_EQ(singular.size(), 1u);
  EXPECT_EQ(singular[0].value, c.condition_number);
  EXPECT_EQ(singular[0].limit, 1.0);
}

TEST(CheckPose, M3WorkspaceIsFarFromSingular) {
  // The sampler keeps only poses check_pose accepts, so the interesting number is how
  // far below the bound they stay: a well designed hexapod stays close to its home value.
  test::PoseSampler sampler(m3(), 23, m3().pivot);
  double worst = 0;
  for (int n = 0; n < 5000; ++n) worst = std::max(worst, check(sampler.next()).condition_number);
  std::printf("M3 normalized condition number: at most %.4g over the sampled workspace\n", worst);
  EXPECT_LT(worst, 6.0);
}

TEST(CheckPose, NotANumberIsRejectedBeforeAnythingElse) {
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    Pose p;
    p.psi = bad;
    p.x = 50;  // out of range too, but a non-finite pose is not examined further
    const PoseCheck c = check(p);
    EXPECT_FALSE(c.reachable);
    ASSERT_EQ(c.reasons.size(), 1u);
    EXPECT_EQ(c.reasons[0].violation, Violation::not_finite);
    EXPECT_EQ(c.reasons[0].index, static_cast<int>(Axis::psi));
    EXPECT_EQ(c.reasons[0].text, "psi is not a finite number");
  }
}

TEST(CheckPose, DeltasUseThePivot) {
  const Vec3 pivot(0, 0, 100);
  const Pose p = pose_from_mm_deg({1, 0, 0, 1, 0, 0});
  const PoseCheck c = check_pose(m3().geometry, m3().workspace, p, pivot);
  EXPECT_EQ(c.leg_deltas, leg_deltas(m3().geometry, p, pivot));
}

TEST(CheckPose, ViolationNames) {
  EXPECT_EQ(to_string(Violation::not_finite), "not_finite");
  EXPECT_EQ(to_string(Violation::axis_range), "axis_range");
  EXPECT_EQ(to_string(Violation::leg_stroke), "leg_stroke");
  EXPECT_EQ(to_string(Violation::joint_angle), "joint_angle");
  EXPECT_EQ(to_string(Violation::singularity), "singularity");
}

}  // namespace
}  // namespace hexapod::kin
