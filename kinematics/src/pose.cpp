#include "hexapod/kinematics/pose.hpp"

#include <cmath>

namespace hexapod::kin {

Pose pose_from_mm_deg(const std::array<double, 6>& v) {
  return Pose{v[0], v[1], v[2], deg_to_rad(v[3]), deg_to_rad(v[4]), deg_to_rad(v[5])};
}

std::array<double, 6> pose_to_mm_deg(const Pose& p) {
  return {p.x, p.y, p.z, rad_to_deg(p.theta), rad_to_deg(p.phi), rad_to_deg(p.psi)};
}

namespace {
struct Elementary {
  Mat3 rx, ry, rz, drx, dry, drz;
};

Elementary elementary(double theta, double phi, double psi) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double cp = std::cos(psi), sp = std::sin(psi);
  Elementary e;
  e.rx << 1, 0, 0, 0, cf, -sf, 0, sf, cf;
  e.ry << ct, 0, st, 0, 1, 0, -st, 0, ct;
  e.rz << cp, -sp, 0, sp, cp, 0, 0, 0, 1;
  e.drx << 0, 0, 0, 0, -sf, -cf, 0, cf, -sf;
  e.dry << -st, 0, ct, 0, 0, 0, -ct, 0, -st;
  e.drz << -sp, -cp, 0, cp, -sp, 0, 0, 0, 0;
  return e;
}
}  // namespace

Mat3 rotation_matrix(double theta, double phi, double psi) {
  // Expanded form of Rz(psi) Ry(theta) Rx(phi); cheaper than three products.
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double cp = std::cos(psi), sp = std::sin(psi);
  Mat3 r;
  r << cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
       sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
       -st, ct * sf, ct * cf;
  return r;
}

RotationDerivatives rotation_derivatives(double theta, double phi, double psi) {
  const Elementary e = elementary(theta, phi, psi);
  const Mat3 zy = e.rz * e.ry;
  RotationDerivatives d;
  d.r = zy * e.rx;
  d.d_theta = e.rz * e.dry * e.rx;
  d.d_phi = zy * e.drx;
  d.d_psi = e.drz * e.ry * e.rx;
  return d;
}

}  // namespace hexapod::kin
