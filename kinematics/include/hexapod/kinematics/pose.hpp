#pragma once
// A platform pose and its rotation matrix, in the conventions of the M3 spec:
// translation of the pivot from home, then R = Rz(psi) * Ry(theta) * Rx(phi).
#include <array>
#include <numbers>
#include <string_view>

#include "hexapod/kinematics/types.hpp"

namespace hexapod::kin {

struct Pose {
  double x = 0.0;      // mm, lateral
  double y = 0.0;      // mm, longitudinal (beam direction)
  double z = 0.0;      // mm, vertical, from the home height
  double theta = 0.0;  // rad, roll about y
  double phi = 0.0;    // rad, pitch about x
  double psi = 0.0;    // rad, yaw about z

  PoseVector vector() const { return PoseVector(x, y, z, theta, phi, psi); }
  static Pose from_vector(const PoseVector& v) { return Pose{v[0], v[1], v[2], v[3], v[4], v[5]}; }
  double operator[](int axis) const { return vector()[axis]; }
  bool operator==(const Pose&) const = default;
};

// Axis index order used everywhere: x, y, z, theta, phi, psi.
enum class Axis : int { x = 0, y = 1, z = 2, theta = 3, phi = 4, psi = 5 };
inline constexpr std::array<std::string_view, 6> kAxisNames = {"x", "y", "z", "theta", "phi", "psi"};
inline constexpr bool is_angular(int axis) { return axis >= 3; }

inline constexpr double deg_to_rad(double deg) { return deg * std::numbers::pi / 180.0; }
inline constexpr double rad_to_deg(double rad) { return rad * 180.0 / std::numbers::pi; }

// Pose with mm and degrees (the protocol's units) to internal mm and radians, and back.
Pose pose_from_mm_deg(const std::array<double, 6>& mm_deg);
std::array<double, 6> pose_to_mm_deg(const Pose& pose);

// R = Rz(psi) * Ry(theta) * Rx(phi).
Mat3 rotation_matrix(double theta, double phi, double psi);

// The partial derivatives of R with respect to theta, phi and psi.
struct RotationDerivatives {
  Mat3 r;
  Mat3 d_theta;
  Mat3 d_phi;
  Mat3 d_psi;
};
RotationDerivatives rotation_derivatives(double theta, double phi, double psi);

}  // namespace hexapod::kin
