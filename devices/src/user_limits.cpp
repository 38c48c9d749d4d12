#include "hexapod/devices/user_limits.hpp"

#include <fmt/format.h>

#include <cmath>

#include "device_values.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::dev {

namespace {

int limit_axis_index(const std::string& name) {
  for (int a = 0; a < 6; ++a)
    if (kin::kAxisNames[a] == name) return a;
  return -1;
}

bool is_finite_number(const Json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

// What a value may be off a limit and still count as on it: the frames' conversion
// brings a value typed equal to a limit back 1e-15 off.
double on_limit_slack(double v) { return 1e-9 * (1 + std::abs(v)); }

double limit_protocol_value(int a, double internal) { return kin::is_angular(a) ? kin::rad_to_deg(internal) : internal; }

}  // namespace

Result<UserLimits> UserLimits::from_json(const Json& value) {
  if (!value.is_object())
    return Error{reason::kInvalidValue,
                 "user_limits is {axis: [min, max]} (mm, deg), e.g. {\"z\": [-1, 1]}, got " + value.dump()};
  UserLimits limits;
  for (const auto& [name, range] : value.items()) {
    const int a = limit_axis_index(name);
    if (a < 0)
      return Error{reason::kInvalidValue, "user_limits: '" + name + "' is not an axis (x, y, z, theta, phi, psi)"};
    if (!range.is_array() || range.size() != 2 || !is_finite_number(range[0]) || !is_finite_number(range[1]))
      return Error{reason::kInvalidValue,
                   "user_limits: " + name + " takes [min, max], two finite numbers, got " + range.dump()};
    const double min = range[0].get<double>(), max = range[1].get<double>();
    if (!(min < max))
      return Error{reason::kInvalidValue, fmt::format("user_limits: {} min {} is not below max {}", name, min, max)};
    limits.axes_[a] = AxisLimit{min, max};
  }
  limits.json_ = value;
  return limits;
}

AxisValues UserLimits::excess(const AxisValues& axes) const {
  AxisValues out{};
  for (int a = 0; a < 6; ++a) {
    if (!axes_[a]) continue;
    const double v = axes[a];
    if (v - axes_[a]->max > on_limit_slack(v)) out[a] = v - axes_[a]->max;
    else if (axes_[a]->min - v > on_limit_slack(v)) out[a] = v - axes_[a]->min;
  }
  return out;
}

std::vector<kin::Reason> UserLimits::reasons(const AxisValues& axes, const AxisValues& allowed,
                                             const kin::WorkspaceLimits& machine) const {
  std::vector<kin::Reason> out;
  const AxisValues beyond = excess(axes);
  for (int a = 0; a < 6; ++a) {
    const bool same_side = beyond[a] * allowed[a] > 0;
    if (beyond[a] == 0 || (same_side && std::abs(beyond[a]) <= std::abs(allowed[a]) + on_limit_slack(axes[a])))
      continue;
    const double v = axes[a], min = axes_[a]->min, max = axes_[a]->max;
    const bool above = beyond[a] > 0;
    const char* unit = unit_of(a);
    kin::Reason r;
    r.violation = kin::Violation::axis_range;
    r.index = a;
    r.value = v;
    r.limit = above ? max : min;
    r.unit = unit;
    r.text = fmt::format("{} = {:.7g} {} is {} the user limit {:.7g} {} (user_limits; the machine's range is "
                         "[{:.7g}, {:.7g}] {})",
                         kin::kAxisNames[a], v, unit, above ? "above" : "below", r.limit, unit,
                         limit_protocol_value(a, machine.axes[a].min), limit_protocol_value(a, machine.axes[a].max),
                         unit);
    if (allowed[a] != 0)
      r.text += fmt::format(", {} ({:.7g} {} {}, against {:.7g} {} {} before): an axis outside its user limits may "
                            "only come closer to them",
                            same_side ? "farther outside it" : "outside them on the other side", std::abs(beyond[a]),
                            unit, above ? "above" : "below", std::abs(allowed[a]), unit,
                            allowed[a] > 0 ? "above" : "below");
    out.push_back(std::move(r));
  }
  return out;
}

std::string join_reasons(const std::vector<kin::Reason>& reasons) {
  std::string text;
  for (const auto& r : reasons) text += (text.empty() ? "" : "; ") + r.text;
  return text;
}

}  // namespace hexapod::dev
