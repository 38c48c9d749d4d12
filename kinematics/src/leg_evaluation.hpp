#pragma once
// Internal: one evaluation of the six legs at a pose, shared by inverse kinematics,
// the Jacobian, forward kinematics and move validation so that none of them computes
// the rotation or the leg vectors twice, and so that all of them get bit-identical
// leg lengths for the same pose.
//
// The hot path is written in scalars rather than Eigen expressions: at the project's
// -O2, GCC leaves the small Eigen products and the comma initializer as calls, which
// cost more than the arithmetic they do.
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <numbers>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::kin::detail {

struct SinCos {
  double sin = 0.0;
  double cos = 1.0;
};

// Largest |angle| that sin_cos evaluates with its own polynomials.
inline constexpr double kPolynomialTrigLimit = std::numbers::pi / 4;

// sin and cos of one angle. For |x| <= pi/4 (every pose of a hexapod's workspace,
// and every Newton iterate near one) from their Taylor polynomials, inline; beyond
// that, and for non-finite x, from libm. Why not libm throughout: its sincos costs
// about 11 ns a call here, so the three angles were a third of an inverse
// kinematics, and the calls also keep the compiler from interleaving them.
//
// Accuracy: at |x| = pi/4 the first omitted terms (x^19/19! for sin, x^18/18! for
// cos) are below 1e-19 relative, and the polynomials are summed by Estrin's scheme
// (short dependency chains) with the large leading terms added last, so the results
// are within 1 ulp of libm's (tested). cos's 1 - x^2/2 is added with its rounding
// error recovered (as in fdlibm's kernel), which keeps 1 ulp up to pi/4.
inline SinCos sin_cos(double x) {
  if (!(std::fabs(x) <= kPolynomialTrigLimit)) [[unlikely]]
    return {std::sin(x), std::cos(x)};
  const double z = x * x, z2 = z * z, z4 = z2 * z2;
  // sin x = x + x z (s0 + s1 z + ... + s7 z^7), s_k = (-1)^(k+1) / (2k+3)!
  const double s01 = -1.0 / 6.0 + z * (1.0 / 120.0);
  const double s23 = -1.0 / 5040.0 + z * (1.0 / 362880.0);
  const double s45 = -1.0 / 39916800.0 + z * (1.0 / 6227020800.0);
  const double s67 = -1.0 / 1307674368000.0 + z * (1.0 / 355687428096000.0);
  const double sin_tail = (s01 + z2 * s23) + z4 * (s45 + z2 * s67);
  // cos x = 1 - z/2 + z^2 (c0 + c1 z + ... + c6 z^6), c_k = (-1)^k / (2k+4)!
  const double c01 = 1.0 / 24.0 + z * (-1.0 / 720.0);
  const double c23 = 1.0 / 40320.0 + z * (-1.0 / 3628800.0);
  const double c45 = 1.0 / 479001600.0 + z * (-1.0 / 87178291200.0);
  const double c6 = 1.0 / 20922789888000.0;
  const double cos_tail = (c01 + z2 * c23) + z4 * (c45 + z2 * c6);
  const double half_z = 0.5 * z;
  const double w = 1.0 - half_z;
  return {x + (x * z) * sin_tail, w + (((1.0 - w) - half_z) + z2 * cos_tail)};
}

// R = Rz(psi) Ry(theta) Rx(phi), expanded (cheaper than three products), row major.
struct Rotation {
  double m[3][3];
};

inline Rotation rotation_from(const SinCos& theta, const SinCos& phi, const SinCos& psi) {
  const double ct = theta.cos, st = theta.sin, cf = phi.cos, sf = phi.sin, cp = psi.cos, sp = psi.sin;
  return {{{cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf},
           {sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf},
           {-st, ct * sf, ct * cf}}};
}

inline Mat3 to_matrix(const Rotation& r) {
  Mat3 out;
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) out(row, col) = r.m[row][col];
  return out;
}

// What every leg needs from a pose: R and where the pivot is, (x, y, z + h) + c.
struct PoseFrame {
  SinCos psi;  // kept for the Jacobian's theta rate
  Rotation r;
  double pivot_position[3];
};

inline PoseFrame frame_of(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  PoseFrame f;
  f.psi = sin_cos(pose.psi);
  f.r = rotation_from(sin_cos(pose.theta), sin_cos(pose.phi), f.psi);
  f.pivot_position[0] = pose.x + pivot.x();
  f.pivot_position[1] = pose.y + pivot.y();
  f.pivot_position[2] = (pose.z + g.home_height) + pivot.z();
  return f;
}

// One leg: its arm q = R (p - c) and its vector P = (x, y, z + h) + c + q - b. Both
// the lengths-only path and the full evaluation go through here, so they agree to
// the last bit. Written out per component: as a loop over three, GCC -O2 keeps the
// loop and passes every component through the stack.
struct LegValues {
  double arm_x, arm_y, arm_z;
  double x, y, z;  // the leg vector P
  double length;
};

inline LegValues leg_values(const PoseFrame& f, const Vec3& plate_joint, const Vec3& base_joint, const Vec3& pivot) {
  const auto& m = f.r.m;
  const double px = plate_joint.x() - pivot.x(), py = plate_joint.y() - pivot.y(), pz = plate_joint.z() - pivot.z();
  LegValues out;
  out.arm_x = m[0][0] * px + m[0][1] * py + m[0][2] * pz;
  out.arm_y = m[1][0] * px + m[1][1] * py + m[1][2] * pz;
  out.arm_z = m[2][0] * px + m[2][1] * py + m[2][2] * pz;
  out.x = (f.pivot_position[0] + out.arm_x) - base_joint.x();
  out.y = (f.pivot_position[1] + out.arm_y) - base_joint.y();
  out.z = (f.pivot_position[2] + out.arm_z) - base_joint.z();
  out.length = std::sqrt(out.x * out.x + out.y * out.y + out.z * out.z);
  return out;
}

// Inverse kinematics' path: the six lengths and nothing else.
inline void evaluate_lengths(const Geometry& g, const Pose& pose, const Vec3& pivot, LegVector& lengths) {
  const PoseFrame f = frame_of(g, pose, pivot);
  for (int i = 0; i < kLegs; ++i) lengths[i] = leg_values(f, g.plate_joints[i], g.base_joints[i], pivot).length;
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
  const PoseFrame f = frame_of(g, pose, pivot);
  out.sin_psi = f.psi.sin;
  out.cos_psi = f.psi.cos;
  out.r = to_matrix(f.r);
  for (int i = 0; i < kLegs; ++i) {
    const LegValues leg = leg_values(f, g.plate_joints[i], g.base_joints[i], pivot);
    out.arms[i] = Vec3(leg.arm_x, leg.arm_y, leg.arm_z);
    out.vectors[i] = Vec3(leg.x, leg.y, leg.z);
    out.lengths[i] = leg.length;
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
