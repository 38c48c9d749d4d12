#include "hexapod/kinematics/jacobian.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

namespace hexapod::kin {

LengthsAndJacobian lengths_and_jacobian(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  const RotationDerivatives d = rotation_derivatives(pose.theta, pose.phi, pose.psi);
  const Vec3 t = Vec3(pose.x, pose.y, pose.z + g.home_height) + pivot - d.r * pivot;
  LengthsAndJacobian out;
  for (int i = 0; i < kLegs; ++i) {
    const Vec3 arm = g.plate_joints[i] - pivot;  // joint relative to the rotation centre
    const Vec3 leg = t + d.r * g.plate_joints[i] - g.base_joints[i];
    const double length = leg.norm();
    const Vec3 n = leg / length;
    out.lengths[i] = length;
    out.jacobian.block<1, 3>(i, 0) = n.transpose();
    out.jacobian(i, 3) = n.dot(d.d_theta * arm);
    out.jacobian(i, 4) = n.dot(d.d_phi * arm);
    out.jacobian(i, 5) = n.dot(d.d_psi * arm);
  }
  return out;
}

Jacobian jacobian(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  return lengths_and_jacobian(g, pose, pivot).jacobian;
}

double normalized_condition_number(const Geometry& g, const Jacobian& j) {
  Jacobian scaled = j;
  scaled.rightCols<3>() /= g.characteristic_length;
  const Eigen::Matrix<double, 6, 6> gram = scaled.transpose() * scaled;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(gram, Eigen::EigenvaluesOnly);
  const double lo = eigen.eigenvalues()[0];
  const double hi = eigen.eigenvalues()[5];
  if (!(lo > 0) || !std::isfinite(hi)) return std::numeric_limits<double>::infinity();
  return std::sqrt(hi / lo);
}

}  // namespace hexapod::kin
