#include "hexapod/kinematics/pose.hpp"

#include <cmath>

#include "leg_evaluation.hpp"

namespace hexapod::kin {

Pose pose_from_mm_deg(const std::array<double, 6>& v) {
  return Pose{v[0], v[1], v[2], deg_to_rad(v[3]), deg_to_rad(v[4]), deg_to_rad(v[5])};
}

std::array<double, 6> pose_to_mm_deg(const Pose& p) {
  return {p.x, p.y, p.z, rad_to_deg(p.theta), rad_to_deg(p.phi), rad_to_deg(p.psi)};
}

// The same sines, cosines and products as the leg evaluation, so that a caller
// composing its own legs from R (the motion planner) agrees with leg_lengths.
Mat3 rotation_matrix(double theta, double phi, double psi) {
  return detail::to_matrix(
      detail::rotation_from(detail::sin_cos(theta), detail::sin_cos(phi), detail::sin_cos(psi)));
}

RotationDerivatives rotation_derivatives(double theta, double phi, double psi) {
  const detail::SinCos t = detail::sin_cos(theta), f = detail::sin_cos(phi), p = detail::sin_cos(psi);
  const double ct = t.cos, st = t.sin, cf = f.cos, sf = f.sin, cp = p.cos, sp = p.sin;
  RotationDerivatives d;
  d.r = detail::to_matrix(detail::rotation_from(t, f, p));
  // Term by term derivatives of the expanded matrix.
  d.d_theta << -cp * st, cp * ct * sf, cp * ct * cf,
               -sp * st, sp * ct * sf, sp * ct * cf,
               -ct, -st * sf, -st * cf;
  d.d_phi << 0, cp * st * cf + sp * sf, -cp * st * sf + sp * cf,
             0, sp * st * cf - cp * sf, -sp * st * sf - cp * cf,
             0, ct * cf, -ct * sf;
  d.d_psi << -sp * ct, -sp * st * sf - cp * cf, -sp * st * cf + cp * sf,
             cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
             0, 0, 0;
  return d;
}

}  // namespace hexapod::kin
