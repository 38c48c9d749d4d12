#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::kin {

std::array<Vec3, kLegs> leg_vectors(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  const Mat3 r = rotation_matrix(pose.theta, pose.phi, pose.psi);
  // Rotating about the pivot c: q -> t + c + R (q - c), with t the pivot's translation.
  const Vec3 t = Vec3(pose.x, pose.y, pose.z + g.home_height) + pivot - r * pivot;
  std::array<Vec3, kLegs> legs;
  for (int i = 0; i < kLegs; ++i) legs[i] = t + r * g.plate_joints[i] - g.base_joints[i];
  return legs;
}

LegVector leg_lengths(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  const auto vectors = leg_vectors(g, pose, pivot);
  LegVector lengths;
  for (int i = 0; i < kLegs; ++i) lengths[i] = vectors[i].norm();
  return lengths;
}

LegVector leg_deltas(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  return leg_lengths(g, pose, pivot) - g.length_at_zero;
}

}  // namespace hexapod::kin
