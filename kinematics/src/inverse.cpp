#include "hexapod/kinematics/inverse.hpp"

#include "leg_evaluation.hpp"

namespace hexapod::kin {

std::array<Vec3, kLegs> leg_vectors(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  detail::LegEvaluation legs;
  detail::evaluate_legs(g, pose, pivot, legs);
  return legs.vectors;
}

LegVector leg_lengths(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  detail::LegEvaluation legs;
  detail::evaluate_legs(g, pose, pivot, legs);
  return legs.lengths;
}

LegVector leg_deltas(const Geometry& g, const Pose& pose, const Vec3& pivot) {
  return leg_lengths(g, pose, pivot) - g.length_at_zero;
}

}  // namespace hexapod::kin
