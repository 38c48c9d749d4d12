#include "hexapod/motion/path.hpp"

#include <cmath>

namespace hexapod::motion {

using kin::Mat3;
using kin::Vec3;

namespace {

// One elementary rotation and its derivatives along the path: with the angle linear
// in s at rate w, d^n/ds^n Rot(angle(s)) = Rot (w K)^n, K the axis' cross-product matrix.
struct AxisRotation {
  std::array<Mat3, 4> d;  // derivatives 0..3 with respect to s
};

AxisRotation axis_rotation(const Mat3& rotation, const Mat3& k, double rate) {
  AxisRotation out;
  const Mat3 wk = rate * k;
  out.d[0] = rotation;
  out.d[1] = rotation * wk;
  out.d[2] = out.d[1] * wk;
  out.d[3] = out.d[2] * wk;
  return out;
}

Mat3 cross_matrix(const Vec3& axis) {
  Mat3 k;
  k << 0, -axis.z(), axis.y(), axis.z(), 0, -axis.x(), -axis.y(), axis.x(), 0;
  return k;
}

}  // namespace

StraightLinePath::StraightLinePath(const kin::Geometry& g, const kin::Pose& from, const kin::Pose& to,
                                   const Vec3& pivot)
    : from_(from), to_(to), pivot_(pivot), delta_(to.vector() - from.vector()),
      length_at_zero_(g.length_at_zero) {
  rotates_ = delta_.tail<3>().cwiseAbs().maxCoeff() > 0;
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
  const Mat3 r = kin::rotation_matrix(p.theta, p.phi, p.psi);
  const Vec3 t(p.x, p.y, p.z);
  LegVector out;
  for (int i = 0; i < kin::kLegs; ++i) out[i] = (t + offset_[i] + r * arm_[i]).norm() - length_at_zero_[i];
  return out;
}

LegDerivatives StraightLinePath::derivatives(double s) const {
  const kin::Pose p = pose(s);
  const Vec3 t(p.x, p.y, p.z);
  const Vec3 dt = delta_.head<3>();
  std::array<Mat3, 4> r;  // R and its first three derivatives along s
  if (rotates_) {
    const double cz = std::cos(p.psi), sz = std::sin(p.psi);
    const double cy = std::cos(p.theta), sy = std::sin(p.theta);
    const double cx = std::cos(p.phi), sx = std::sin(p.phi);
    Mat3 rz, ry, rx;
    rz << cz, -sz, 0, sz, cz, 0, 0, 0, 1;
    ry << cy, 0, sy, 0, 1, 0, -sy, 0, cy;
    rx << 1, 0, 0, 0, cx, -sx, 0, sx, cx;
    const AxisRotation a = axis_rotation(rz, cross_matrix(Vec3::UnitZ()), delta_[5]);
    const AxisRotation b = axis_rotation(ry, cross_matrix(Vec3::UnitY()), delta_[3]);
    const AxisRotation c = axis_rotation(rx, cross_matrix(Vec3::UnitX()), delta_[4]);
    // Leibniz for three factors: R^(n) = sum over i+j+k=n of n!/(i! j! k!) A^(i) B^(j) C^(k).
    std::array<std::array<Mat3, 4>, 4> ab;
    for (int i = 0; i <= 3; ++i)
      for (int j = 0; i + j <= 3; ++j) ab[i][j] = a.d[i] * b.d[j];
    static constexpr int kFactorial[4] = {1, 1, 2, 6};
    for (int n = 0; n <= 3; ++n) {
      Mat3 sum = Mat3::Zero();
      for (int i = 0; i <= n; ++i)
        for (int j = 0; i + j <= n; ++j) {
          const int k = n - i - j;
          const double weight = double(kFactorial[n]) / (kFactorial[i] * kFactorial[j] * kFactorial[k]);
          sum += weight * ab[i][j] * c.d[k];
        }
      r[n] = sum;
    }
  } else {
    r[0] = kin::rotation_matrix(p.theta, p.phi, p.psi);
    r[1] = r[2] = r[3] = Mat3::Zero();
  }

  LegDerivatives out;
  for (int i = 0; i < kin::kLegs; ++i) {
    const Vec3 leg = t + offset_[i] + r[0] * arm_[i];
    const Vec3 d1 = dt + r[1] * arm_[i];
    const Vec3 d2 = r[2] * arm_[i];
    const Vec3 d3 = r[3] * arm_[i];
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
