#include "hexapod/motion/path.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace hexapod::motion {

using kin::Mat3;
using kin::Vec3;

StraightLinePath::StraightLinePath(const kin::Geometry& g, const kin::Pose& from, const kin::Pose& to,
                                   const Vec3& pivot)
    : from_(from), to_(to), pivot_(pivot), delta_(to.vector() - from.vector()),
      length_at_zero_(g.length_at_zero) {
  rotates_ = delta_.tail<3>().cwiseAbs().maxCoeff() > 0;
  fixed_rotation_ = kin::rotation_matrix(from.theta, from.phi, from.psi);
  for (int i = 0; i < kin::kLegs; ++i) {
    arm_[i] = g.plate_joints[i] - pivot;
    offset_[i] = Vec3(0, 0, g.home_height) + pivot - g.base_joints[i];
  }
}

kin::Pose StraightLinePath::pose(double s) const {
  return kin::Pose::from_vector(from_.vector() + s * delta_);
}

LegVector StraightLinePath::leg_positions(double s) const {
  const kin::Pose p = pose(s);
  const Mat3 r = rotates_ ? kin::rotation_matrix(p.theta, p.phi, p.psi) : fixed_rotation_;
  const Vec3 t(p.x, p.y, p.z);
  LegVector out;
  for (int i = 0; i < kin::kLegs; ++i) out[i] = (t + offset_[i] + r * arm_[i]).norm() - length_at_zero_[i];
  return out;
}

LegDerivatives StraightLinePath::derivatives(double s) const {
  const kin::Pose p = pose(s);
  const Vec3 t(p.x, p.y, p.z);
  const Vec3 dt = delta_.head<3>();
  // With the angles linear in s, R' = [W] R for the spatial angular rate
  // W = w_psi z + w_theta Rz(psi) y + w_phi Rz(psi) Ry(theta) x (per unit s), so an arm
  // a = R q has a' = W x a, a'' = W' x a + W x a', a''' = W'' x a + 2 W' x a' + W x a''.
  Mat3 r;
  Vec3 w = Vec3::Zero(), w1 = Vec3::Zero(), w2 = Vec3::Zero();
  if (rotates_) {
    const double ct = std::cos(p.theta), st = std::sin(p.theta);
    const double cf = std::cos(p.phi), sf = std::sin(p.phi);
    const double cp = std::cos(p.psi), sp = std::sin(p.psi);
    r << cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
         sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
         -st, ct * sf, ct * cf;
    const double wt = delta_[3], wf = delta_[4], wp = delta_[5];
    const Vec3 e_theta(-sp, cp, 0);              // Rz(psi) y
    const Vec3 e_phi(cp * ct, sp * ct, -st);     // Rz(psi) Ry(theta) x
    const Vec3 e_theta_psi(-cp, -sp, 0);         // d e_theta / d psi
    const Vec3 e_phi_psi(-sp * ct, cp * ct, 0);  // d e_phi / d psi
    const Vec3 e_phi_theta(-cp * st, -sp * st, -ct);
    const Vec3 e_phi_psi_psi(-cp * ct, -sp * ct, 0);
    const Vec3 e_phi_psi_theta(sp * st, -cp * st, 0);
    const Vec3 e_phi_theta_theta(-cp * ct, -sp * ct, st);
    w = Vec3(0, 0, wp) + wt * e_theta + wf * e_phi;
    w1 = wt * wp * e_theta_psi + wf * (wp * e_phi_psi + wt * e_phi_theta);
    w2 = -wt * wp * wp * e_theta +
         wf * (wp * wp * e_phi_psi_psi + 2 * wp * wt * e_phi_psi_theta + wt * wt * e_phi_theta_theta);
  } else {
    r = fixed_rotation_;
  }

  LegDerivatives out;
  for (int i = 0; i < kin::kLegs; ++i) {
    const Vec3 arm = r * arm_[i];
    const Vec3 leg = t + offset_[i] + arm;
    Vec3 d1 = dt, d2 = Vec3::Zero(), d3 = Vec3::Zero();
    if (rotates_) {
      const Vec3 a1 = w.cross(arm);
      const Vec3 a2 = w1.cross(arm) + w.cross(a1);
      d3 = w2.cross(arm) + 2 * w1.cross(a1) + w.cross(a2);
      d1 += a1;
      d2 = a2;
    }
    const double l = leg.norm();
    const double l1 = leg.dot(d1) / l;
    const double l2 = (d1.squaredNorm() + leg.dot(d2) - l1 * l1) / l;
    const double l3 = (3 * d1.dot(d2) + leg.dot(d3) - 3 * l1 * l2) / l;
    out.position[i] = l - length_at_zero_[i];
    out.first[i] = l1;
    out.second[i] = l2;
    out.third[i] = l3;
  }
  return out;
}

}  // namespace hexapod::motion
