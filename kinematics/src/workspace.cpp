#include "hexapod/kinematics/workspace.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "hexapod/kinematics/jacobian.hpp"
#include "leg_evaluation.hpp"

namespace hexapod::kin {

std::string_view to_string(Violation v) {
  switch (v) {
    case Violation::not_finite: return "not_finite";
    case Violation::axis_range: return "axis_range";
    case Violation::leg_stroke: return "leg_stroke";
    case Violation::joint_angle: return "joint_angle";
    case Violation::singularity: return "singularity";
  }
  return "unknown";
}

namespace {
std::string axis_unit(int axis) { return is_angular(axis) ? "deg" : "mm"; }
double axis_display(int axis, double v) { return is_angular(axis) ? rad_to_deg(v) : v; }

std::string number(double v) { return fmt::format("{:.6g}", v); }

void check_cone(PoseCheck& out, int leg, const char* joint, const Vec3& leg_dir, const Vec3& axis,
                const std::optional<double>& cone) {
  if (!cone) return;
  const double angle = std::acos(std::clamp(leg_dir.dot(axis), -1.0, 1.0));
  if (angle > *cone) {
    out.reasons.push_back({Violation::joint_angle, leg, rad_to_deg(angle), rad_to_deg(*cone), "deg",
                           fmt::format("leg {} {} joint angle {} deg is above the limit {} deg", leg + 1,
                                       joint, number(rad_to_deg(angle)), number(rad_to_deg(*cone)))});
  }
}
}  // namespace

PoseCheck check_pose(const Geometry& g, const WorkspaceLimits& limits, const Pose& pose, const Vec3& pivot) {
  PoseCheck out;
  const PoseVector v = pose.vector();
  for (int a = 0; a < 6; ++a) {
    if (!std::isfinite(v[a])) {
      out.reasons.push_back({Violation::not_finite, a, v[a], 0, axis_unit(a),
                             fmt::format("{} is not a finite number", kAxisNames[a])});
    }
  }
  if (!out.reasons.empty()) return out;

  for (int a = 0; a < 6; ++a) {
    const AxisRange& r = limits.axes[a];
    const double shown = axis_display(a, v[a]);
    if (v[a] > r.max) {
      out.reasons.push_back({Violation::axis_range, a, shown, axis_display(a, r.max), axis_unit(a),
                             fmt::format("{} = {} {} is above the maximum {} {}", kAxisNames[a], number(shown),
                                         axis_unit(a), number(axis_display(a, r.max)), axis_unit(a))});
    } else if (v[a] < r.min) {
      out.reasons.push_back({Violation::axis_range, a, shown, axis_display(a, r.min), axis_unit(a),
                             fmt::format("{} = {} {} is below the minimum {} {}", kAxisNames[a], number(shown),
                                         axis_unit(a), number(axis_display(a, r.min)), axis_unit(a))});
    }
  }

  detail::LegEvaluation legs;
  detail::evaluate_legs(g, pose, pivot, legs);
  out.leg_deltas = legs.lengths - g.length_at_zero;
  for (int i = 0; i < kLegs; ++i) {
    const double d = out.leg_deltas[i];
    if (d > g.stroke_max[i]) {
      out.reasons.push_back({Violation::leg_stroke, i, d, g.stroke_max[i], "mm",
                             fmt::format("leg {} length change {} mm is above the stroke maximum {} mm", i + 1,
                                         number(d), number(g.stroke_max[i]))});
    } else if (d < g.stroke_min[i]) {
      out.reasons.push_back({Violation::leg_stroke, i, d, g.stroke_min[i], "mm",
                             fmt::format("leg {} length change {} mm is below the stroke minimum {} mm", i + 1,
                                         number(d), number(g.stroke_min[i]))});
    }
    const Vec3 dir = legs.vectors[i] / legs.lengths[i];  // base joint towards plate joint
    check_cone(out, i, "base", dir, g.base_joint_axis, g.base_cone_half_angle);
    check_cone(out, i, "plate", legs.r.transpose() * -dir, g.plate_joint_axis, g.plate_cone_half_angle);
  }

  Jacobian j;
  detail::jacobian_from(legs, j);
  out.condition_number = normalized_condition_number(g, j);
  if (!(out.condition_number <= limits.max_condition_number)) {
    out.reasons.push_back({Violation::singularity, -1, out.condition_number, limits.max_condition_number, "",
                           fmt::format("too close to a singularity: condition number {} is above the limit {}",
                                       number(out.condition_number), number(limits.max_condition_number))});
  }
  out.reachable = out.reasons.empty();
  return out;
}

}  // namespace hexapod::kin
