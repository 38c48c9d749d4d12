#include "hexapod/kinematics/forward.hpp"

#include <Eigen/LU>
#include <cmath>

#include "hexapod/kinematics/jacobian.hpp"

namespace hexapod::kin {

std::string_view to_string(ForwardStatus status) {
  switch (status) {
    case ForwardStatus::converged: return "converged";
    case ForwardStatus::max_iterations: return "max_iterations";
    case ForwardStatus::diverged: return "diverged";
    case ForwardStatus::singular: return "singular";
    case ForwardStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

namespace {
bool within_bounds(const PoseVector& v, const ForwardOptions& o) {
  if (!v.allFinite()) return false;
  return v.head<3>().cwiseAbs().maxCoeff() <= o.max_translation &&
         v.tail<3>().cwiseAbs().maxCoeff() <= o.max_angle;
}
}  // namespace

ForwardResult forward(const Geometry& g, const LegVector& lengths, const Pose& seed, const Vec3& pivot,
                      const ForwardOptions& options) {
  ForwardResult result;
  if (!lengths.allFinite() || (lengths.array() <= 0).any()) return result;  // invalid_input

  PoseVector x = seed.vector();
  if (!within_bounds(x, options)) {
    result.status = ForwardStatus::diverged;
    return result;
  }
  for (int iteration = 0;; ++iteration) {
    const LengthsAndJacobian lj = lengths_and_jacobian(g, Pose::from_vector(x), pivot);
    const LegVector error = lj.lengths - lengths;
    result.residual = error.cwiseAbs().maxCoeff();
    result.iterations = iteration;
    result.pose = Pose::from_vector(x);
    if (!std::isfinite(result.residual)) {
      result.status = ForwardStatus::diverged;
      return result;
    }
    if (result.residual <= options.tolerance) {
      result.status = ForwardStatus::converged;
      return result;
    }
    if (iteration >= options.max_iterations) {
      result.status = ForwardStatus::max_iterations;
      return result;
    }
    // A pivoted LU: the Jacobian of a Stewart platform is well scaled away from
    // singularities, and the reciprocal condition estimate catches the rest.
    const Eigen::PartialPivLU<Jacobian> lu(lj.jacobian);
    if (!(lu.rcond() >= options.min_reciprocal_condition)) {
      result.status = ForwardStatus::singular;
      return result;
    }
    x -= lu.solve(error);
    if (!within_bounds(x, options)) {
      result.status = ForwardStatus::diverged;
      result.iterations = iteration + 1;
      return result;
    }
  }
}

ForwardResult forward_from_deltas(const Geometry& g, const LegVector& deltas, const Pose& seed,
                                  const Vec3& pivot, const ForwardOptions& options) {
  return forward(g, deltas + g.length_at_zero, seed, pivot, options);
}

}  // namespace hexapod::kin
