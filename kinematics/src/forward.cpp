#include "hexapod/kinematics/forward.hpp"

#include <algorithm>
#include <cmath>

#include "leg_evaluation.hpp"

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
  return v.head<3>().cwiseAbs().maxCoeff() <= o.max_translation && v.tail<3>().cwiseAbs().maxCoeff() <= o.max_angle;
}

using RowMajor6 = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;

// Largest coordinate difference, rotations weighed by the characteristic length (mm).
double scaled_distance(const PoseVector& a, const PoseVector& b, double length) {
  const PoseVector d = a - b;
  return std::max(d.head<3>().cwiseAbs().maxCoeff(), length * d.tail<3>().cwiseAbs().maxCoeff());
}

double one_norm(const RowMajor6& a) { return a.cwiseAbs().colwise().sum().maxCoeff(); }

// The inverse of the Jacobian with its rotational columns divided by the geometry's
// characteristic length (so that every entry is of order one), and its exact
// reciprocal 1-norm condition number. Gauss-Jordan elimination with partial pivoting
// in place: for a 6x6 this is cheaper than an LU followed by a condition estimate
// (about 170 ns against 480 ns here), and the condition number is exact.
struct ScaledInverse {
  RowMajor6 inverse;
  double reciprocal_condition = 0;  // 0 when a pivot vanished
};

void invert_scaled(const Jacobian& j, double length, ScaledInverse& out) {
  RowMajor6& a = out.inverse;
  a = j;
  a.rightCols<3>() /= length;
  const double norm = one_norm(a);
  int swapped_with[6];
  for (int k = 0; k < 6; ++k) {
    int pivot_row = 0;
    const double largest = a.col(k).tail(6 - k).cwiseAbs().maxCoeff(&pivot_row);
    pivot_row += k;
    if (!(largest > 0) || !std::isfinite(largest)) {
      out.reciprocal_condition = 0;
      return;
    }
    swapped_with[k] = pivot_row;
    if (pivot_row != k) a.row(k).swap(a.row(pivot_row));
    const double inv_pivot = 1.0 / a(k, k);
    a(k, k) = 1.0;
    a.row(k) *= inv_pivot;
    const Eigen::Matrix<double, 1, 6> pivot_row_values = a.row(k);
    Eigen::Matrix<double, 6, 1> factors = a.col(k);
    factors(k) = 0.0;
    a.col(k).setZero();
    a(k, k) = pivot_row_values(k);
    a.noalias() -= factors * pivot_row_values;
  }
  // Row swaps of the matrix are column swaps of its inverse, undone in reverse order.
  for (int k = 5; k >= 0; --k)
    if (swapped_with[k] != k) a.col(k).swap(a.col(swapped_with[k]));
  const double inverse_norm = one_norm(a);
  out.reciprocal_condition = std::isfinite(inverse_norm) ? 1.0 / (norm * inverse_norm) : 0.0;
}

}  // namespace

double scaled_reciprocal_condition(const Geometry& g, const Jacobian& j) {
  ScaledInverse inverse;
  invert_scaled(j, g.characteristic_length, inverse);
  return inverse.reciprocal_condition;
}

ForwardResult forward(const Geometry& g, const LegVector& lengths, const Pose& seed, const Vec3& pivot,
                      const ForwardOptions& options) {
  ForwardResult result;
  if (!lengths.allFinite() || (lengths.array() <= 0).any()) return result;  // invalid_input

  PoseVector x = seed.vector();
  result.pose = seed;
  if (!within_bounds(x, options)) {
    result.status = ForwardStatus::diverged;
    return result;
  }
  detail::LegEvaluation legs;
  Jacobian j;
  ScaledInverse inverse;
  const double length = g.characteristic_length;
  bool have_inverse = false;
  PoseVector inverse_at = x;  // where `inverse` was computed
  double previous_residual = 0;
  for (int iteration = 0;; ++iteration) {
    const Pose pose = Pose::from_vector(x);
    // Near where J was last inverted that inverse will most likely do again (below),
    // and then only the lengths are needed: the arms and leg vectors that a fresh J
    // takes are evaluated only when one is due (same lengths to the bit either way).
    const bool near_inverse =
        have_inverse && scaled_distance(x, inverse_at, length) <= options.jacobian_reuse_distance;
    if (near_inverse)
      detail::evaluate_lengths(g, pose, pivot, legs.lengths);
    else
      detail::evaluate_legs(g, pose, pivot, legs);
    const LegVector error = legs.lengths - lengths;
    result.residual = error.cwiseAbs().maxCoeff();
    result.iterations = iteration;
    result.pose = pose;
    if (!std::isfinite(result.residual)) {
      result.status = ForwardStatus::diverged;
      return result;
    }
    const bool close_enough = result.residual <= options.tolerance;
    if (close_enough && have_inverse) {
      // The Jacobian at an iterate within the reuse distance was invertible.
      result.status = ForwardStatus::converged;
      return result;
    }
    if (!close_enough && iteration >= options.max_iterations) {
      result.status = ForwardStatus::max_iterations;
      return result;
    }
    // Newton's step needs J at x; close to where J was last inverted, that inverse
    // is as good (the step error is of order distance / leg length relative, i.e.
    // 1e-4 for 0.05 mm), and skipping the inversion halves the cost of a warm start.
    // A step that did not cut the residual tenfold asks for a fresh Jacobian.
    const bool reuse = near_inverse && result.residual <= 0.1 * previous_residual;
    if (!reuse) {
      if (near_inverse) detail::evaluate_legs(g, pose, pivot, legs);
      detail::jacobian_from(legs, j);
      invert_scaled(j, length, inverse);
      if (!(inverse.reciprocal_condition >= options.min_reciprocal_condition)) {
        // Near a singularity the legs do not determine the pose: even an exact seed
        // is only one of infinitely many answers.
        result.status = ForwardStatus::singular;
        return result;
      }
      have_inverse = true;
      inverse_at = x;
      if (close_enough) {  // the seed itself, at a regular configuration
        result.status = ForwardStatus::converged;
        return result;
      }
    }
    previous_residual = result.residual;
    PoseVector step = inverse.inverse * error;
    step.tail<3>() /= length;
    x -= step;
    if (!within_bounds(x, options)) {
      result.status = ForwardStatus::diverged;
      result.iterations = iteration + 1;
      result.pose = Pose::from_vector(x);
      return result;
    }
  }
}

ForwardResult forward_from_deltas(const Geometry& g, const LegVector& deltas, const Pose& seed, const Vec3& pivot,
                                  const ForwardOptions& options) {
  return forward(g, deltas + g.length_at_zero, seed, pivot, options);
}

}  // namespace hexapod::kin
