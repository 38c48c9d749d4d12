#pragma once
// The analytic Jacobian of leg lengths with respect to the pose.
#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::kin {

struct LengthsAndJacobian {
  LegVector lengths;  // mm, absolute
  Jacobian jacobian;  // row i: d l_i / d(x, y, z [mm], theta, phi, psi [rad])
};

// Both at once: they share the leg vectors and the rotation matrix.
LengthsAndJacobian lengths_and_jacobian(const Geometry& geometry, const Pose& pose,
                                        const Vec3& pivot = Vec3::Zero());

Jacobian jacobian(const Geometry& geometry, const Pose& pose, const Vec3& pivot = Vec3::Zero());

// Condition number of the Jacobian with its rotational columns divided by the
// geometry's characteristic length, so that mm and rad weigh alike. Infinity when
// the matrix is singular.
double normalized_condition_number(const Geometry& geometry, const Jacobian& jacobian);

}  // namespace hexapod::kin
