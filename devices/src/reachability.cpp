#include "reachability.hpp"

#include <fmt/format.h>

#include <cmath>

namespace hexapod::dev {

namespace {

// The machine's axis ranges are on the platform's coordinates about the pivot: in
// frames other than a pivot's those are not the axes the user reads, so a refusal
// says whose values it names.
void say_whose_ranges(const SetPoint& place, kin::PoseCheck& check) {
  if (place.frames() == pivot_frames(place.pivot())) return;
  for (auto& r : check.reasons)
    if (r.violation == kin::Violation::axis_range)
      r.text = "the platform in the machine frame (about the object frame's origin): " + r.text;
}

}  // namespace

TargetCheck check_target(const ReachView& view, const Pose& target) {
  TargetCheck out;
  out.check = kin::check_pose(view.config.geometry, view.config.workspace, target, view.place.pivot());
  say_whose_ranges(view.place, out.check);
  out.machine_reasons = out.check.reasons.size();
  // A move from the set point: an axis the set point has outside its user limit
  // (limits loaded at start-up, a platform homed there) may come closer, not go
  // farther, so that the platform can always be brought back inside.
  for (auto& r : view.limits.reasons(user_axes(target, view.place.frames()), set_point_excess(view),
                                     view.config.workspace)) {
    out.check.reasons.push_back(std::move(r));
    out.check.reachable = false;
  }
  return out;
}

std::vector<kin::Reason> user_limit_reasons(const ReachView& view, const Pose& target) {
  return view.limits.reasons(user_axes(target, view.place.frames()), view.config.workspace);
}

AxisValues set_point_excess(const ReachView& view) {
  return view.limits.excess(user_axes(view.place.pose(), view.place.frames()));
}

bool reachable_axes(const ReachView& view, const PoseVector& axes, const AxisValues& allowed) {
  AxisValues asked{};
  for (int a = 0; a < 6; ++a) asked[a] = to_protocol(a, axes[a]);
  if (!view.limits.reasons(asked, allowed, view.config.workspace).empty()) return false;
  const Pose platform = view.place.platform_of(Pose::from_vector(axes));
  return kin::check_pose(view.config.geometry, view.config.workspace, platform, view.place.pivot()).reachable;
}

double reach_along(const ReachView& view, const PoseVector& from, const PoseVector& direction, double t_max,
                   double resolution, const AxisValues& allowed) {
  double lo = 0, hi = t_max / 256;
  while (hi < t_max && reachable_axes(view, from + hi * direction, allowed)) {
    lo = hi;
    hi *= 2;
  }
  if (hi >= t_max) {
    hi = t_max;
    if (reachable_axes(view, from + hi * direction, allowed)) return hi;
  }
  while (hi - lo > resolution) {
    const double mid = 0.5 * (lo + hi);
    (reachable_axes(view, from + mid * direction, allowed) ? lo : hi) = mid;
  }
  return lo;
}

Json reach_intervals(const ReachView& view) {
  const PoseVector from = view.place.axes_of(view.place.pose()).vector();
  Json out = Json::object();
  const AxisValues allowed = set_point_excess(view);
  if (!reachable_axes(view, from, allowed)) return out;
  for (int a = 0; a < 6; ++a) {
    const auto& range = view.config.workspace.axes[a];
    const double span = 2 * (range.max - range.min) + 1e-3;
    PoseVector unit = PoseVector::Zero();
    unit[a] = 1;
    const double resolution = view.config.axes[a].resolution / 1e5;
    const double up = reach_along(view, from, unit, span, resolution, allowed);
    const double down = reach_along(view, from, -unit, span, resolution, allowed);
    // On the readings' grid, each bound itself reachable: a bound that the halving left
    // a hair inside a grid point (a limit typed as a round number) is that point.
    const double per_unit = decimal_grid(to_protocol(a, view.config.axes[a].resolution / 10));
    auto on_grid_inside = [&](double internal_bound, bool upper) {
      const double v = to_protocol(a, internal_bound) * per_unit;
      const double snapped = (upper ? std::floor(v + 1e-3) : std::ceil(v - 1e-3)) / per_unit + 0.0;
      PoseVector at = from;
      at[a] = from_protocol(a, snapped);
      if (reachable_axes(view, at, allowed)) return snapped;
      return (upper ? std::floor(v) : std::ceil(v)) / per_unit + 0.0;
    };
    out[std::string(kin::kAxisNames[a])] = {on_grid_inside(from[a] - down, false), on_grid_inside(from[a] + up, true)};
  }
  return out;
}

Error with_reach(const ReachView& view, Error refusal, const Pose& target) {
  const PoseVector from = view.place.axes_of(view.place.pose()).vector(), to = view.place.axes_of(target).vector();
  if (!reachable_axes(view, from, set_point_excess(view))) return refusal;
  const Json reach = reach_intervals(view);
  std::string hints;
  for (int a = 0; a < 6; ++a) {
    if (std::abs(to[a] - from[a]) < 1e-12) continue;
    const Json& r = reach[std::string(kin::kAxisNames[a])];
    hints += fmt::format("{}{} from {:.7g} to {:.7g} {}", hints.empty() ? "" : ", ", kin::kAxisNames[a],
                         r[0].get<double>(), r[1].get<double>(), unit_of(a));
  }
  if (!hints.empty()) refusal.desc += "; from here (the other axes where they are) " + hints;
  return refusal;
}

Json check_json(const kin::PoseCheck& check) {
  Json reasons = Json::array();
  Json details = Json::array();
  for (const auto& r : check.reasons) {
    reasons.push_back(r.text);
    details.push_back({{"violation", kin::to_string(r.violation)},
                       {"index", r.index},
                       {"value", r.value},
                       {"limit", r.limit},
                       {"unit", r.unit}});
  }
  return Json{{"reachable", check.reachable}, {"reasons", reasons}, {"details", details}};
}

Error out_of_range(const kin::PoseCheck& check) {
  std::string desc;
  for (const auto& r : check.reasons) desc += (desc.empty() ? "" : "; ") + r.text;
  return Error{reason::kOutOfRange, desc};
}

}  // namespace hexapod::dev
