#pragma once
// The straight line in pose space that a move follows: pose(s) = A + s (B - A) for the
// path parameter s in [0, 1], rotating about a pivot, and the legs along it with their
// derivatives with respect to s (needed to bound leg speed, acceleration and jerk:
// dl/dt = l' s', d2l/dt2 = l'' s'^2 + l' s'', d3l/dt3 = l''' s'^3 + 3 l'' s' s'' + l' s''').
#include <array>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::motion {

using kin::LegVector;

struct LegDerivatives {
  LegVector position;  // mm, leg delta (length minus length at zero)
  LegVector first;     // mm per unit s
  LegVector second;    // mm per unit s^2
  LegVector third;     // mm per unit s^3
};

// Self-contained (copies what it needs from the geometry).
class StraightLinePath {
 public:
  StraightLinePath(const kin::Geometry& geometry, const kin::Pose& from, const kin::Pose& to,
                   const kin::Vec3& pivot);

  kin::Pose pose(double s) const;            // s in [0, 1] (not clamped)
  LegVector leg_positions(double s) const;   // mm, leg deltas at pose(s)
  LegDerivatives derivatives(double s) const;

  const kin::Pose& from() const { return from_; }
  const kin::Pose& to() const { return to_; }
  const kin::Vec3& pivot() const { return pivot_; }
  const kin::PoseVector& delta() const { return delta_; }  // B - A, mm and rad
  bool rotates() const { return rotates_; }

 private:
  kin::Pose from_, to_;
  kin::Vec3 pivot_;
  kin::PoseVector delta_;
  bool rotates_ = false;
  kin::Mat3 fixed_rotation_;  // R along a path that does not rotate
  std::array<kin::Vec3, kin::kLegs> arm_;     // p_i - pivot, platform frame, mm
  std::array<kin::Vec3, kin::kLegs> offset_;  // (0, 0, h) + pivot - b_i, mm
  LegVector length_at_zero_;
};

}  // namespace hexapod::motion
