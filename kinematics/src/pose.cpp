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

Mat3 rotation_matrix(double theta, double phi, double psi) {
  return detail::rotation_from_trig(std::cos(theta), std::sin(theta), std::cos(phi), std::sin(phi), std::cos(psi),
                                    std::sin(psi));
}

RotationDerivatives rotation_derivatives(double theta, double phi, double psi) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double cp = std::cos(psi), sp = std::sin(psi);
  RotationDerivatives d;
  d.r = detail::rotation_from_trig(ct, st, cf, sf, cp, sp);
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
