#include "hexapod/kinematics/geometry.hpp"

#include <cmath>
#include <numbers>

namespace hexapod::kin {

namespace {
bool finite(const Vec3& v) { return v.allFinite(); }
std::string leg_field(const char* field, int leg) {
  return std::string(field) + "[" + std::to_string(leg) + "] (leg " + std::to_string(leg + 1) + ")";
}
}  // namespace

std::optional<std::string> validate(const Geometry& g) {
  for (int i = 0; i < kLegs; ++i) {
    if (!finite(g.base_joints[i])) return leg_field("base_joints", i) + " is not finite";
    if (!finite(g.plate_joints[i])) return leg_field("plate_joints", i) + " is not finite";
    if (!std::isfinite(g.length_at_zero[i]) || g.length_at_zero[i] <= 0)
      return leg_field("length_at_zero", i) + " must be a positive length";
    if (!std::isfinite(g.stroke_min[i]) || !std::isfinite(g.stroke_max[i]) ||
        g.stroke_min[i] >= g.stroke_max[i])
      return leg_field("stroke", i) + " must have stroke_min < stroke_max";
    if (g.length_at_zero[i] + g.stroke_min[i] <= 0)
      return leg_field("stroke_min", i) + " would make the leg shorter than zero";
  }
  if (!std::isfinite(g.home_height) || g.home_height <= 0) return "home_height must be positive";
  if (!std::isfinite(g.characteristic_length) || g.characteristic_length <= 0)
    return "characteristic_length must be positive";
  for (const auto& [name, cone] : {std::pair{"base_cone_half_angle", g.base_cone_half_angle},
                                   std::pair{"plate_cone_half_angle", g.plate_cone_half_angle}}) {
    if (cone && (!std::isfinite(*cone) || *cone <= 0 || *cone > std::numbers::pi))
      return std::string(name) + " must be in (0, 180] degrees";
  }
  if (std::abs(g.base_joint_axis.norm() - 1.0) > 1e-9) return "base_joint_axis must be a unit vector";
  if (std::abs(g.plate_joint_axis.norm() - 1.0) > 1e-9) return "plate_joint_axis must be a unit vector";
  return std::nullopt;
}

}  // namespace hexapod::kin
