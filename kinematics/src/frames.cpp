#include "hexapod/kinematics/frames.hpp"

#include <cmath>

namespace hexapod::kin {

Transform Transform::from_pose(const Pose& pose) {
  return Transform{rotation_matrix(pose.theta, pose.phi, pose.psi), Vec3(pose.x, pose.y, pose.z)};
}

Vec3 angles_of(const Mat3& r) {
  // R(2,0) = -sin(theta); phi and psi from the third row and the first column. Near
  // theta = +-90 deg (far outside any hexapod's range) phi and psi are not separable.
  const double theta = std::atan2(-r(2, 0), std::hypot(r(0, 0), r(1, 0)));
  const double phi = std::atan2(r(2, 1), r(2, 2));
  const double psi = std::atan2(r(1, 0), r(0, 0));
  return Vec3(theta, phi, psi);
}

Pose Transform::to_pose() const {
  const Vec3 a = angles_of(rotation);
  return Pose{translation.x(), translation.y(), translation.z(), a[0], a[1], a[2]};
}

Transform Transform::operator*(const Transform& inner) const {
  return Transform{rotation * inner.rotation, rotation * inner.translation + translation};
}

Transform Transform::inverse() const {
  const Mat3 back = rotation.transpose();
  return Transform{back, -(back * translation)};
}

// The pivot's platform point c is at c at home (M's origin is P's at home) and at
// c + (x, y, z) after the move: T_MP = (R, c + t - R c).
Transform platform_in_machine(const Pose& p, const Vec3& pivot) {
  const Mat3 r = rotation_matrix(p.theta, p.phi, p.psi);
  return Transform{r, pivot + Vec3(p.x, p.y, p.z) - r * pivot};
}

Pose pose_about(const Transform& t, const Vec3& pivot) {
  const Vec3 a = angles_of(t.rotation);
  const Vec3 moved = t.rotation * pivot + t.translation - pivot;
  return Pose{moved.x(), moved.y(), moved.z(), a[0], a[1], a[2]};
}

Pose axes_from_platform(const Frames& frames, const Pose& about_pivot) {
  const Transform mp = platform_in_machine(about_pivot, frames.pivot());
  return (Transform::from_pose(frames.user).inverse() * mp * Transform::from_pose(frames.object)).to_pose();
}

Pose platform_from_axes(const Frames& frames, const Pose& axes) {
  const Transform mp =
      Transform::from_pose(frames.user) * Transform::from_pose(axes) * Transform::from_pose(frames.object).inverse();
  return pose_about(mp, frames.pivot());
}

Pose move_in_object(const Pose& axes, const Pose& delta) {
  return (Transform::from_pose(axes) * Transform::from_pose(delta)).to_pose();
}

}  // namespace hexapod::kin
