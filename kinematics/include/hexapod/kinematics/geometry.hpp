#pragma once
// The immutable description of a 6-leg Stewart platform. Every kinematics function
// takes it by const reference; nothing in this library keeps geometry elsewhere.
#include <array>
#include <optional>
#include <string>

#include "hexapod/kinematics/types.hpp"

namespace hexapod::kin {

struct Geometry {
  std::array<Vec3, kLegs> base_joints;   // mm, base frame
  std::array<Vec3, kLegs> plate_joints;  // mm, platform frame
  double home_height = 0.0;              // mm, platform origin above base origin at home
  LegVector length_at_zero = LegVector::Zero();  // mm, leg length at zero motor position
  LegVector stroke_min = LegVector::Zero();      // mm, lowest leg delta (length - length_at_zero)
  LegVector stroke_max = LegVector::Zero();      // mm, highest leg delta
  // Optional joint limits: the largest angle between a leg and its joint's axis.
  std::optional<double> base_cone_half_angle;   // rad, against base_joint_axis
  std::optional<double> plate_cone_half_angle;  // rad, against plate_joint_axis (platform frame)
  Vec3 base_joint_axis = Vec3::UnitZ();          // unit, base frame
  Vec3 plate_joint_axis = -Vec3::UnitZ();        // unit, platform frame (points down the leg)
  // The length that makes rotations comparable with translations in the
  // singularity measure (the plate's joint radius is a good choice).
  double characteristic_length = 1.0;  // mm
};

// Empty when the geometry is usable; otherwise the first problem, naming the field.
std::optional<std::string> validate(const Geometry& geometry);

}  // namespace hexapod::kin
