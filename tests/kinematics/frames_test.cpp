// Frames: the axes are T_UO = T_MU^-1 * T_MP * T_PO (kinematics/frames.hpp), checked
// against 4x4 homogeneous matrices built here from Eigen's angle-axis rotations.
#include "hexapod/kinematics/frames.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace hexapod::kin {
namespace {

using Mat4 = Eigen::Matrix4d;

// R = Rz(psi) * Ry(theta) * Rx(phi), as a homogeneous matrix with translation (x, y, z).
Mat4 homogeneous(const Pose& p) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(p.psi, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(p.theta, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(p.phi, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(p.x, p.y, p.z);
  return m;
}

// T_MP of a pose about a pivot c: the platform point c goes from c to c + t, rotated by R.
Mat4 platform(const Pose& p, const Eigen::Vector3d& c) {
  Mat4 shift_in = Mat4::Identity(), shift_out = Mat4::Identity();
  shift_in.topRightCorner<3, 1>() = -c;
  shift_out.topRightCorner<3, 1>() = c + Eigen::Vector3d(p.x, p.y, p.z);
  Pose rotation_only = p;
  rotation_only.x = rotation_only.y = rotation_only.z = 0;
  return shift_out * homogeneous(rotation_only) * shift_in;
}

Pose random_pose(std::mt19937& rng, double mm, double deg) {
  std::uniform_real_distribution<double> t(-mm, mm), a(-deg_to_rad(deg), deg_to_rad(deg));
  return Pose{t(rng), t(rng), t(rng), a(rng), a(rng), a(rng)};
}

void expect_same(const Mat4& a, const Mat4& b, double tolerance) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(a(i, j), b(i, j), tolerance) << "(" << i << "," << j << ")";
}

TEST(Frames, AxesAreTheObjectInTheUserFrameAtRandomFramesAndPoses) {
  std::mt19937 rng(20261217);
  for (int trial = 0; trial < 200; ++trial) {
    const Frames frames{random_pose(rng, 300, 30), random_pose(rng, 300, 30)};
    const Pose about_pivot = random_pose(rng, 20, 5);
    const Mat4 expected =
        homogeneous(frames.user).inverse() * platform(about_pivot, frames.pivot()) * homogeneous(frames.object);
    const Pose axes = axes_from_platform(frames, about_pivot);
    expect_same(homogeneous(axes), expected, 1e-9);
  }
}

TEST(Frames, AxesToMachineAndBackTo1e9) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const Frames frames{random_pose(rng, 300, 30), random_pose(rng, 300, 30)};
    const Pose axes = random_pose(rng, 50, 10);
    const Pose back = axes_from_platform(frames, platform_from_axes(frames, axes));
    const PoseVector diff = back.vector() - axes.vector();
    EXPECT_LT(diff.cwiseAbs().maxCoeff(), 1e-9) << trial;
    // And the platform's place: T_MU * T_UO * T_PO^-1.
    const Pose about_pivot = platform_from_axes(frames, axes);
    expect_same(platform(about_pivot, frames.pivot()),
                homogeneous(frames.user) * homogeneous(axes) * homogeneous(frames.object).inverse(), 1e-9);
  }
}

TEST(Frames, APivotIsTheCaseOfEqualTranslatedFrames) {
  // U = O = (c, 0, 0, 0): the axes are the pose about c itself.
  const Vec3 c(12, -5, 80);
  const Frames frames{Pose{c.x(), c.y(), c.z()}, Pose{c.x(), c.y(), c.z()}};
  const Pose p{0.3, -0.2, 1.5, deg_to_rad(0.4), deg_to_rad(-0.1), deg_to_rad(0.25)};
  const PoseVector diff = axes_from_platform(frames, p).vector() - p.vector();
  EXPECT_LT(diff.cwiseAbs().maxCoeff(), 1e-12);
  // Zero frames: the axes are the platform pose about its origin.
  const PoseVector zero = axes_from_platform(Frames{}, p).vector() - p.vector();
  EXPECT_LT(zero.cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Frames, AMoveInTheObjectFrameGoesAlongTheObjectsOwnAxes) {
  // O turned 90 deg about z in the platform: a step along O's x is a step along U's y.
  const Frames frames{Pose{}, Pose{0, 0, 0, 0, 0, deg_to_rad(90)}};
  const Pose axes = axes_from_platform(frames, Pose{});
  const Pose moved = move_in_object(axes, Pose{1.0, 0, 0, 0, 0, 0});
  EXPECT_NEAR(moved.x - axes.x, 0.0, 1e-12);
  EXPECT_NEAR(moved.y - axes.y, 1.0, 1e-12);
  // The platform itself moved 1 mm along y of the machine.
  const Pose platform_after = platform_from_axes(frames, moved);
  EXPECT_NEAR(platform_after.y, 1.0, 1e-12);
  EXPECT_NEAR(platform_after.x, 0.0, 1e-12);
  // A rotation about O's x, with O tilted: the same as composing the matrices.
  std::mt19937 rng(3);
  const Pose start = random_pose(rng, 5, 3), delta = random_pose(rng, 1, 1);
  expect_same(homogeneous(move_in_object(start, delta)), homogeneous(start) * homogeneous(delta), 1e-12);
}

}  // namespace
}  // namespace hexapod::kin
