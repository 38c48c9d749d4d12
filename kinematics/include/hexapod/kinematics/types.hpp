#pragma once
// Fixed-size value types shared by every kinematics function.
#include <Eigen/Core>

namespace hexapod::kin {

inline constexpr int kLegs = 6;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using LegVector = Eigen::Matrix<double, kLegs, 1>;     // one value per leg (usually mm)
using PoseVector = Eigen::Matrix<double, 6, 1>;        // x, y, z (mm), theta, phi, psi (rad)
using Jacobian = Eigen::Matrix<double, kLegs, 6>;      // d(leg length)/d(pose): mm/mm and mm/rad

}  // namespace hexapod::kin
