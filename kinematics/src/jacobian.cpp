#include "hexapod/kinematics/jacobian.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "leg_evaluation.hpp"

namespace hexapod::kin {

LengthsAndJacobian lengths_and_jacobian(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  detail::LegEvaluation legs;
  detail::evaluate_legs(g, pose, pivot, legs);
  LengthsAndJacobian out;
  out.lengths = legs.lengths;
  detail::jacobian_from(legs, out.jacobian);
  return out;
}

Jacobian jacobian(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  return lengths_and_jacobian(g, pose, pivot).jacobian;
}

double normalized_condition_number(const Geometry& g, const Jacobian& j) {
  if (!j.allFinite()) return std::numeric_limits<double>::infinity();
  Jacobian scaled = j;
  scaled.rightCols<3>() /= g.characteristic_length;
  // The singular values of J are the square roots of the eigenvalues of J^T J; the
  // symmetric eigen solver on the 6x6 Gram matrix is several times cheaper than an SVD
  // and exact enough for a bound in the hundreds (it resolves condition numbers up to
  // about 1e7 before rounding dominates, and reports anything beyond as huge).
  const Eigen::Matrix<double, 6, 6> gram = scaled.transpose() * scaled;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(gram, Eigen::EigenvaluesOnly);
  const double lo = eigen.eigenvalues()[0];
  const double hi = eigen.eigenvalues()[5];
  if (!(lo > 0) || !std::isfinite(hi)) return std::numeric_limits<double>::infinity();
  return std::sqrt(hi / lo);
}

}  // namespace hexapod::kin
