#pragma once
// Inverse kinematics: pose -> six leg lengths. Pure functions of the geometry.
#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::kin {

// Absolute leg lengths (mm) for a pose rotating about `pivot` (platform frame, mm).
LegVector leg_lengths(const Geometry& geometry, const Pose& pose, const Vec3& pivot = Vec3::Zero());

// Leg length minus the leg's length at zero (mm): what the motors see.
LegVector leg_deltas(const Geometry& geometry, const Pose& pose, const Vec3& pivot = Vec3::Zero());

// The leg vectors P_i = T + R p_i - b_i (mm, base frame).
std::array<Vec3, kLegs> leg_vectors(const Geometry& geometry, const Pose& pose,
                                    const Vec3& pivot = Vec3::Zero());

}  // namespace hexapod::kin
