#pragma once
// Forward kinematics: six leg lengths -> pose, by Newton-Raphson with the analytic
// Jacobian. The caller gives the seed (the last good pose, or home); the result
// always says whether it converged.
#include <string_view>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::kin {

struct ForwardOptions {
  double tolerance = 1e-9;          // mm, largest leg residual accepted
  int max_iterations = 30;          // Newton steps before giving up
  double max_translation = 500.0;   // mm, |x|,|y|,|z| beyond this is divergence
  double max_angle = 1.2;           // rad, |theta|,|phi|,|psi| beyond this is divergence
  // mm (rotations times the characteristic length): an iterate this close to where the
  // Jacobian was last inverted reuses that inverse (0: a fresh Jacobian every step).
  double jacobian_reuse_distance = 0.05;
  // Below this reciprocal condition number (scaled_reciprocal_condition) an iterate's
  // Jacobian counts as singular.
  double min_reciprocal_condition = 1e-12;
};

enum class ForwardStatus {
  converged,       // residual <= tolerance
  max_iterations,  // still above tolerance after max_iterations
  diverged,        // left the bounds of ForwardOptions, or produced a non-finite value
  singular,        // Jacobian not invertible at an iterate (or at the seed, when it already fits)
  invalid_input,   // a leg length that is not finite or not positive
};
std::string_view to_string(ForwardStatus status);

// 1 / cond_1 of the Jacobian with its rotational columns divided by the geometry's
// characteristic length; 0 when the matrix is exactly singular. Exact, not estimated.
double scaled_reciprocal_condition(const Geometry& geometry, const Jacobian& jacobian);

struct ForwardResult {
  ForwardStatus status = ForwardStatus::invalid_input;
  Pose pose;            // meaningful only when converged (otherwise the last iterate)
  int iterations = 0;   // Newton steps taken
  double residual = 0;  // mm, largest |l_i(pose) - l_i measured| at the returned pose
  bool ok() const { return status == ForwardStatus::converged; }
};

// `lengths` are absolute leg lengths (mm).
ForwardResult forward(const Geometry& geometry, const LegVector& lengths, const Pose& seed,
                      const Vec3& pivot = Vec3::Zero(), const ForwardOptions& options = {});

// Same, from leg deltas (length minus length at zero, mm).
ForwardResult forward_from_deltas(const Geometry& geometry, const LegVector& deltas, const Pose& seed,
                                  const Vec3& pivot = Vec3::Zero(), const ForwardOptions& options = {});

}  // namespace hexapod::kin
