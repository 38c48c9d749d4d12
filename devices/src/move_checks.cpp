#include "move_checks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace hexapod::dev::checks {

double leg_worst(const LegVector& error) { return error.cwiseAbs().maxCoeff(); }

std::pair<double, int> pose_ratio(const kin::PoseVector& error, const kin::PoseVector& threshold) {
  double worst = 0;
  int axis = 0;
  for (int a = 0; a < 6; ++a) {
    const double r = std::abs(error[a]) / threshold[a];
    if (r > worst) {
      worst = r;
      axis = a;
    }
  }
  return {worst, axis};
}

std::pair<double, int> off_segment(const kin::Pose& from_pose, const kin::Pose& to, const kin::Pose& pose,
                                   const kin::PoseVector& threshold) {
  const kin::PoseVector from = from_pose.vector();
  const kin::PoseVector span = to.vector() - from;
  const kin::PoseVector scaled_span = span.cwiseQuotient(threshold);
  const kin::PoseVector scaled_offset = (pose.vector() - from).cwiseQuotient(threshold);
  const double length2 = scaled_span.squaredNorm();
  const double s = length2 > 0 ? std::clamp(scaled_offset.dot(scaled_span) / length2, 0.0, 1.0) : 0.0;
  return pose_ratio(pose.vector() - (from + s * span), threshold);
}

std::optional<DynamicViolation> dynamic_violation(const LegVector& leg_error, const kin::PoseVector& pose_error,
                                                  std::pair<double, int> off_line, const config::Thresholds& dynamic) {
  const auto [pose_worst, axis] = pose_ratio(pose_error, dynamic.pose);
  const auto [line_worst, line_axis] = off_line;
  int worst_leg = 0;
  leg_error.cwiseAbs().maxCoeff(&worst_leg);
  const bool leg_bad = std::abs(leg_error[worst_leg]) > dynamic.leg;
  if (!leg_bad && pose_worst <= 1.0 && line_worst <= 1.0) return std::nullopt;
  DynamicViolation v;
  v.what = leg_bad ? fmt::format("leg {} error {:.2f} um is beyond the dynamic threshold {:.2f} um", worst_leg + 1,
                                 leg_error[worst_leg] * 1e3, dynamic.leg * 1e3)
           : pose_worst > 1.0
               ? fmt::format("{} is beyond the dynamic threshold", axis_error_text(axis, pose_error[axis]))
               : fmt::format("the platform is off the straight line beyond the dynamic threshold in {}",
                             kin::kAxisNames[line_axis]);
  v.worst_leg = worst_leg;
  v.off_line = line_worst > 1.0;
  return v;
}

double static_leg_allowance(const config::Thresholds& thresholds, const config::LegDrive& legs) {
  return thresholds.leg + 0.5 / legs.encoder_counts_per_mm;
}

std::string pose_text(const kin::Pose& p) {
  const auto v = kin::pose_to_mm_deg(p);
  // Fixed decimals at the axes' resolutions (1 um, ~0.02 urad), so that -1e-20 reads 0.
  auto clean = [](double x, int decimals) { return std::abs(x) < 0.5 * std::pow(10.0, -decimals) ? 0.0 : x; };
  return fmt::format("({:.4f}, {:.4f}, {:.4f} mm, {:.6f}, {:.6f}, {:.6f} deg)", clean(v[0], 4), clean(v[1], 4),
                     clean(v[2], 4), clean(v[3], 6), clean(v[4], 6), clean(v[5], 6));
}

std::string axis_error_text(int axis, double error) {
  return kin::is_angular(axis) ? fmt::format("{} error {:.3g} urad", kin::kAxisNames[axis], error * 1e6)
                               : fmt::format("{} error {:.3g} um", kin::kAxisNames[axis], error * 1e3);
}

std::string deviation_text(int axis, double value) {
  return kin::is_angular(axis) ? fmt::format("{} {:.1f} urad", kin::kAxisNames[axis], value * 1e6)
                               : fmt::format("{} {:.1f} um", kin::kAxisNames[axis], value * 1e3);
}

}  // namespace hexapod::dev::checks
