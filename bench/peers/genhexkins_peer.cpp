#include "genhexkins_peer.hpp"

#include <cmath>

namespace peer::genhexkins {
namespace {

// posemath's pieces, as plain values.
struct RotationMatrix {
  Cartesian x, y, z;  // columns, as posemath's PmRotationMatrix
};

RotationMatrix rpy_matrix(double roll, double pitch, double yaw) {
  const double sr = std::sin(roll), cr = std::cos(roll);
  const double sp = std::sin(pitch), cp = std::cos(pitch);
  const double sy = std::sin(yaw), cy = std::cos(yaw);
  RotationMatrix m;
  m.x = {cp * cy, cp * sy, -sp};
  m.y = {sr * sp * cy - cr * sy, sr * sp * sy + cr * cy, sr * cp};
  m.z = {cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp};
  return m;
}

inline Cartesian times(const RotationMatrix& m, const Cartesian& v) {
  return {m.x.x * v.x + m.y.x * v.y + m.z.x * v.z, m.x.y * v.x + m.y.y * v.y + m.z.y * v.z,
          m.x.z * v.x + m.y.z * v.y + m.z.z * v.z};
}
inline Cartesian plus(const Cartesian& a, const Cartesian& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Cartesian minus(const Cartesian& a, const Cartesian& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Cartesian scaled(const Cartesian& a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline Cartesian cross(const Cartesian& a, const Cartesian& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double magnitude(const Cartesian& a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

using Matrix6 = double[kStruts][kStruts];

// Solves a x = rhs in place of rhs by LU decomposition with partial pivoting
// (a is overwritten). False when a pivot is zero.
bool lu_solve(Matrix6& a, double rhs[kStruts]) {
  int order[kStruts];
  for (int k = 0; k < kStruts; ++k) {
    int pivot = k;
    for (int r = k + 1; r < kStruts; ++r)
      if (std::fabs(a[r][k]) > std::fabs(a[pivot][k])) pivot = r;
    if (a[pivot][k] == 0.0) return false;
    order[k] = pivot;
    if (pivot != k)
      for (int c = 0; c < kStruts; ++c) std::swap(a[k][c], a[pivot][c]);
    for (int r = k + 1; r < kStruts; ++r) {
      const double factor = a[r][k] / a[k][k];
      a[r][k] = factor;
      for (int c = k + 1; c < kStruts; ++c) a[r][c] -= factor * a[k][c];
    }
  }
  // The whole rows were swapped, multipliers included, so the right-hand side takes
  // every swap before the forward substitution.
  for (int k = 0; k < kStruts; ++k)
    if (order[k] != k) std::swap(rhs[k], rhs[order[k]]);
  for (int k = 0; k < kStruts; ++k)
    for (int r = k + 1; r < kStruts; ++r) rhs[r] -= a[r][k] * rhs[k];
  for (int k = kStruts - 1; k >= 0; --k) {
    for (int c = k + 1; c < kStruts; ++c) rhs[k] -= a[k][c] * rhs[c];
    rhs[k] /= a[k][k];
  }
  return true;
}

}  // namespace

int inverse(const Geometry& g, const Pose& pose, double joints[kStruts]) {
  const RotationMatrix r = rpy_matrix(pose.a, pose.b, pose.c);
  for (int i = 0; i < kStruts; ++i) {
    const Cartesian strut = minus(plus(pose.tran, times(r, g.platform[i])), g.base[i]);
    joints[i] = magnitude(strut);
  }
  return ok;
}

int forward(const Geometry& g, const double joints[kStruts], Pose& pose, int* iterations) {
  for (int i = 0; i < kStruts; ++i)
    if (!(joints[i] > 0.0)) return bad_joint;
  if (iterations) *iterations = 0;
  double conv_err = 1.0;
  for (int iteration = 0;; ++iteration) {
    if (!(std::fabs(conv_err) <= g.max_error)) return no_convergence;
    if (iteration >= g.iter_limit) return iteration_limit;
    const RotationMatrix r = rpy_matrix(pose.a, pose.b, pose.c);
    Matrix6 inverse_jacobian;
    double length_error[kStruts];
    for (int i = 0; i < kStruts; ++i) {
      const Cartesian arm = times(r, g.platform[i]);
      const Cartesian strut = minus(plus(pose.tran, arm), g.base[i]);
      const double length = magnitude(strut);
      if (length == 0.0) return strut_of_zero_length;
      const Cartesian unit = scaled(strut, 1.0 / length);
      length_error[i] = length - joints[i];
      const Cartesian moment = cross(arm, unit);
      inverse_jacobian[i][0] = unit.x;
      inverse_jacobian[i][1] = unit.y;
      inverse_jacobian[i][2] = unit.z;
      inverse_jacobian[i][3] = moment.x;
      inverse_jacobian[i][4] = moment.y;
      inverse_jacobian[i][5] = moment.z;
    }
    // genhexkins stops on the sum of the errors before the step it then takes anyway,
    // one step more than needed; here, as hexapod::kin::forward, on the largest error
    // at the estimate, before stepping (the sum stays the divergence guard above).
    conv_err = 0.0;
    double largest_error = 0.0;
    for (int i = 0; i < kStruts; ++i) {
      conv_err += std::fabs(length_error[i]);
      largest_error = std::fmax(largest_error, std::fabs(length_error[i]));
    }
    if (iterations) *iterations = iteration;
    if (largest_error <= g.conv_criterion) return ok;
    double step[kStruts];
    for (int i = 0; i < kStruts; ++i) step[i] = length_error[i];
    if (!lu_solve(inverse_jacobian, step)) return no_convergence;
    pose.tran.x -= step[0];
    pose.tran.y -= step[1];
    pose.tran.z -= step[2];
    pose.a -= step[3];
    pose.b -= step[4];
    pose.c -= step[5];
  }
}

Geometry from_hexapod(const hexapod::kin::Geometry& geometry, const hexapod::kin::Vec3& pivot) {
  Geometry out;
  for (int i = 0; i < kStruts; ++i) {
    const hexapod::kin::Vec3 b = geometry.base_joints[i] - hexapod::kin::Vec3(0, 0, geometry.home_height) - pivot;
    const hexapod::kin::Vec3 p = geometry.plate_joints[i] - pivot;
    out.base[i] = {b.x(), b.y(), b.z()};
    out.platform[i] = {p.x(), p.y(), p.z()};
  }
  return out;
}

// hexapod::kin's phi is the roll about x, theta the pitch about y, psi the yaw.
Pose from_hexapod(const hexapod::kin::Pose& p) { return Pose{{p.x, p.y, p.z}, p.phi, p.theta, p.psi}; }

hexapod::kin::Pose to_hexapod(const Pose& p) {
  return hexapod::kin::Pose{p.tran.x, p.tran.y, p.tran.z, p.b, p.a, p.c};
}

}  // namespace peer::genhexkins
