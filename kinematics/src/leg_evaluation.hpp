#pragma once
// Internal: one evaluation of the six legs at a pose, shared by inverse kinematics,
// the Jacobian, forward kinematics and move validation so that none of them computes
// the rotation or the leg vectors twice.
#include <Eigen/Geometry>
#include <array>
#include <cmath>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::kin::detail {

// R = Rz(psi) Ry(theta) Rx(phi) from the sines and cosines, expanded (cheaper than
// three products).
inline Mat3 rotation_from_trig(double ct, double st, double cf, double sf, double cp, double sp) {
  Mat3 r;
  r << cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
       sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
       -st, ct * sf, ct * cf;
  return r;
}

struct LegEvaluation {
  Mat3 r;                           // R = Rz(psi) Ry(theta) Rx(phi)
  double sin_psi = 0, cos_psi = 1;  // kept for the Jacobian's theta rate
  std::array<Vec3, kLegs> arms;     // R (p_i - pivot): plate joint about the pivot, base-frame axes, mm
  std::array<Vec3, kLegs> vectors;  // P_i = T + R p_i - b_i, base joint to plate joint, mm
  LegVector lengths;                // |P_i|, mm
};

// The pivot c moves by (x, y, z) from its home place (0, 0, h) + c, and the plate
// rotates about it: P_i = (x, y, z + h) + c + R (p_i - c) - b_i.
inline void evaluate_legs(const Geometry& g, const Pose& pose, const Vec3& pivot, LegEvaluation& out) {
  out.sin_psi = std::sin(pose.psi);
  out.cos_psi = std::cos(pose.psi);
  out.r = rotation_from_trig(std::cos(pose.theta), std::sin(pose.theta), std::cos(pose.phi), std::sin(pose.phi),
                             out.cos_psi, out.sin_psi);
  const Vec3 pivot_position = Vec3(pose.x, pose.y, pose.z + g.home_height) + pivot;
  for (int i = 0; i < kLegs; ++i) {
    out.arms[i] = out.r * (g.plate_joints[i] - pivot);
    out.vectors[i] = pivot_position + out.arms[i] - g.base_joints[i];
    out.lengths[i] = out.vectors[i].norm();
  }
}

// d l_i / d pose from an evaluation. With n_i the leg's unit vector and q_i its arm,
// a rotation at angular rate w changes l_i at n_i . (w x q_i) = w . (q_i x n_i).
// The rates per unit angle are psi: z; theta: Rz(psi) y; phi: R x (R's first column).
inline void jacobian_from(const LegEvaluation& legs, Jacobian& j) {
  const Vec3 w_theta(-legs.sin_psi, legs.cos_psi, 0.0);
  const Vec3 w_phi = legs.r.col(0);
  for (int i = 0; i < kLegs; ++i) {
    const Vec3 n = legs.vectors[i] / legs.lengths[i];
    const Vec3 moment = legs.arms[i].cross(n);
    j(i, 0) = n.x();
    j(i, 1) = n.y();
    j(i, 2) = n.z();
    j(i, 3) = moment.dot(w_theta);
    j(i, 4) = moment.dot(w_phi);
    j(i, 5) = moment.z();
  }
}

}  // namespace hexapod::kin::detail
