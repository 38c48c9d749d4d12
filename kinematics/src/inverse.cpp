#include "hexapod/kinematics/inverse.hpp"

#include "leg_evaluation.hpp"

namespace hexapod::kin {

// Out of line on purpose: one compiled definition gives every caller the same bits
// as lengths_and_jacobian, forward and check_pose (a header copy compiled with other
// flags, e.g. FMA contraction, could differ in the last place); the call costs ~1 ns.

std::array<Vec3, kLegs> leg_vectors(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  detail::LegEvaluation legs;
  detail::evaluate_legs(g, pose, pivot, legs);
  return legs.vectors;
}

LegVector leg_lengths(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  LegVector lengths;
  detail::evaluate_lengths(g, pose, pivot, lengths);
  return lengths;
}

LegVector leg_deltas(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  LegVector lengths;
  detail::evaluate_lengths(g, pose, pivot, lengths);
  return lengths - g.length_at_zero;
}

}  // namespace hexapod::kin
