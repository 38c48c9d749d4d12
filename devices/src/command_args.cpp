#include "command_args.hpp"

#include <fmt/format.h>

#include <cmath>

namespace hexapod::dev {

namespace {

// Named with the value as given: a unit conversion of 1e308 deg would say "inf".
std::optional<Error> absurd(int a, double given, bool relative, const kin::WorkspaceLimits& ranges) {
  if (std::abs(given) <= kAbsurdCoordinate) return std::nullopt;
  const auto& r = ranges.axes[a];
  return Error{reason::kOutOfRange,
               fmt::format("{} {} {:g} {} is beyond the axis range [{:g}, {:g}] {}", kin::kAxisNames[a],
                           relative ? "delta" : "=", given, unit_of(a), to_protocol(a, r.min), to_protocol(a, r.max),
                           unit_of(a))};
}

std::optional<Error> unknown_field(const Json& arg, std::initializer_list<const char*> fields, const char* command,
                                   const std::string& usage) {
  for (const auto& [key, value] : arg.items()) {
    bool known = false;
    for (const char* f : fields) known = known || key == f;
    if (!known) return Error{reason::kInvalidValue, "'" + key + "' is not a " + command + " field: " + usage};
  }
  return std::nullopt;
}

// The "frame" of a relative move: "user" (the default) or "object".
Result<bool> in_object_frame(const Json& value) {
  const std::string frame = value.is_string() ? value.get<std::string>() : value.dump();
  if (frame != "user" && frame != "object")
    return Error{reason::kInvalidValue,
                 "frame '" + frame + "': a relative move is in the \"user\" frame (the default) or the \"object\" frame"};
  return frame == "object";
}

Result<motion::TrajectoryTiming> trajectory_timing(const Json& arg, std::size_t points, const std::string& usage) {
  motion::TrajectoryTiming timing;
  if (arg.contains("speed") == arg.contains("times"))
    return Error{reason::kInvalidValue, "give either speed or times: " + usage};
  if (arg.contains("speed")) {
    const auto v = finite_number(arg["speed"]);
    if (!v || !(*v > 0))
      return Error{reason::kInvalidValue, "speed must be a number above 0 (mm/s), got " + arg["speed"].dump()};
    timing.speed_mm_s = *v;
    return timing;
  }
  if (!arg["times"].is_array() || arg["times"].size() != points)
    return Error{reason::kInvalidValue,
                 fmt::format("times must hold one time per point ({}), got {}", points, arg["times"].dump())};
  timing.times_s.push_back(0);
  for (const auto& t : arg["times"]) {
    const auto n = finite_number(t);
    if (!n) return not_finite("times", t);
    timing.times_s.push_back(*n);
  }
  return timing;
}

}  // namespace

Result<AxisRequest> axis_request(const Json& arg, bool relative, const kin::WorkspaceLimits& ranges) {
  AxisRequest out;
  out.relative = relative;
  auto take = [&](int a, double given) {
    auto& slot = out.values[a];
    slot = relative ? slot.value_or(0) + given : given;
  };
  if (arg.is_array()) {
    if (arg.size() != 6)
      return Error{reason::kInvalidValue,
                   "a position is 6 numbers (x, y, z mm, theta, phi, psi deg), got " + std::to_string(arg.size())};
    for (int a = 0; a < 6; ++a) {
      auto n = finite_number(arg[a]);
      if (!n) return not_finite(std::string(kin::kAxisNames[a]), arg[a]);
      if (auto e = absurd(a, *n, relative, ranges)) return *e;
      take(a, *n);
    }
    return out;
  }
  if (!arg.is_object() || arg.empty())
    return Error{reason::kInvalidValue, "expected axes and values, e.g. {\"x\": 1, \"z\": -2} (mm, deg), got " + arg.dump()};
  bool any_axis = false;
  for (auto it = arg.begin(); it != arg.end(); ++it) {
    if (it.key() == "frame" && relative) {
      auto object = in_object_frame(it.value());
      if (!object) return object.error();
      out.in_object = object.value();
      continue;
    }
    const int a = axis_index(it.key());
    if (a < 0)
      return Error{reason::kUnknownAttribute,
                   "'" + it.key() + "' is not an axis (x, y, z, theta, phi, psi)" + (relative ? ", nor \"frame\"" : "")};
    auto n = finite_number(it.value());
    if (!n) return not_finite(it.key(), it.value());
    if (auto e = absurd(a, *n, relative, ranges)) return *e;
    take(a, *n);
    any_axis = true;
  }
  if (!any_axis) return Error{reason::kInvalidValue, "no axis to move, e.g. {\"x\": 1} (mm, deg)"};
  return out;
}

Result<TrajectoryRequest> trajectory_request(const Json& arg, const kin::WorkspaceLimits& ranges) {
  const std::string usage =
      "Trajectory takes {\"points\": [{\"x\": 1, \"z\": 0.2}, ...], \"speed\": mm/s} or with \"times\": "
      "[s, ...] (one per point, from the start) instead of speed; axes a point leaves out keep the previous "
      "point's value; optional \"overshoot_tolerance\": how far (mm, deg) an axis may pass beyond two "
      "consecutive points between them, default 0";
  if (!arg.is_object() || !arg.contains("points") || !arg["points"].is_array() || arg["points"].empty())
    return Error{reason::kInvalidValue, usage + ", got " + arg.dump()};
  if (auto e = unknown_field(arg, {"points", "speed", "times", "overshoot_tolerance"}, "Trajectory", usage)) return *e;
  const Json& given = arg["points"];
  if (given.size() > kMaxTrajectoryPoints)
    return Error{reason::kInvalidValue,
                 fmt::format("{} points: a trajectory takes at most {}", given.size(), kMaxTrajectoryPoints)};
  TrajectoryRequest out;
  for (std::size_t k = 0; k < given.size(); ++k) {
    auto point = axis_request(given[k], false, ranges);
    if (!point) {
      Error e = point.error();
      e.desc = fmt::format("point {}: {}", k + 1, e.desc);
      return e;
    }
    out.points.push_back(point.value());
  }
  auto timing = trajectory_timing(arg, given.size(), usage);
  if (!timing) return timing.error();
  out.timing = timing.value();
  if (arg.contains("overshoot_tolerance")) {  // 0 (the default): shape-preserving, never past the points
    const auto v = finite_number(arg["overshoot_tolerance"]);
    if (!v || !(*v >= 0))
      return Error{reason::kInvalidValue, "overshoot_tolerance must be a number of 0 or more (mm, deg), got " +
                                              arg["overshoot_tolerance"].dump()};
    out.shape.overshoot_mm = from_protocol(0, *v);
    out.shape.overshoot_rad = from_protocol(3, *v);
  }
  return out;
}

Result<FlyScanArgs> fly_scan_args(const Json& arg, const kin::WorkspaceLimits& ranges) {
  const std::string usage =
      "FlyScan takes {\"axes\": {\"z\": [start, end]}, \"intervals\": N, \"time\": s per interval} "
      "(mm, deg; optional \"output\": 1-16, \"pulse_width\": s)";
  if (!arg.is_object() || !arg.contains("axes") || !arg["axes"].is_object() || arg["axes"].empty())
    return Error{reason::kInvalidValue, usage + ", got " + arg.dump()};
  if (auto e = unknown_field(arg, {"axes", "intervals", "time", "output", "pulse_width"}, "FlyScan", usage)) return *e;
  Json first = Json::object(), last = Json::object();
  for (const auto& [name, range] : arg["axes"].items()) {
    if (axis_index(name) < 0)
      return Error{reason::kUnknownAttribute, "'" + name + "' is not an axis (x, y, z, theta, phi, psi)"};
    if (!range.is_array() || range.size() != 2)
      return Error{reason::kInvalidValue,
                   name + " takes [start, end] (" + unit_of(axis_index(name)) + "), got " + range.dump()};
    first[name] = range[0];
    last[name] = range[1];
  }
  if (!arg.contains("intervals") || !arg["intervals"].is_number_integer())
    return Error{reason::kInvalidValue, "intervals must be a whole number (triggers = intervals + 1): " + usage};
  const auto time = arg.contains("time") ? finite_number(arg["time"]) : std::nullopt;
  if (!time) return Error{reason::kInvalidValue, "time (s per interval) must be a finite number: " + usage};
  FlyScanArgs out;
  if (arg.contains("output")) {
    if (!arg["output"].is_number_integer())
      return Error{reason::kInvalidValue, "output must be a whole number (1-16), got " + arg["output"].dump()};
    out.output.output = arg["output"].get<int>();
  }
  if (arg.contains("pulse_width")) {
    const auto width = finite_number(arg["pulse_width"]);
    if (!width) return not_finite("pulse_width", arg["pulse_width"]);
    out.output.pulse_width = *width;
  }
  auto start = axis_request(first, false, ranges);
  if (!start) return start.error();
  auto end = axis_request(last, false, ranges);
  if (!end) return end.error();
  out.axes = arg["axes"];
  out.first = start.value();
  out.last = end.value();
  out.intervals = arg["intervals"].get<int>();
  out.interval_s = *time;
  return out;
}

Result<RecordArgs> record_args(const Json& arg) {
  if (!arg.is_object() || arg.empty())
    return Error{reason::kInvalidValue, "Record takes {\"on\": true|false} and/or {\"clear\": true}, got " + arg.dump()};
  for (const auto& [key, value] : arg.items()) {
    if ((key != "on" && key != "clear") || !value.is_boolean())
      return Error{reason::kInvalidValue,
                   "Record takes {\"on\": true|false, \"clear\": true|false}: '" + key + "': " + value.dump()};
  }
  RecordArgs out;
  out.clear = arg.value("clear", false);
  if (arg.contains("on")) out.on = arg["on"].get<bool>();
  return out;
}

Result<RecorderQuery> recorder_query(const Json& argument) {
  const Json arg = argument.is_null() ? Json::object() : argument;
  if (!arg.is_object())
    return Error{reason::kInvalidValue, "RecordedData takes {\"from\": s, \"to\": s, \"every\": n}, got " + arg.dump()};
  RecorderQuery q;
  for (const auto& [key, value] : arg.items()) {
    if (key == "from" || key == "to") {
      const auto t = finite_number(value);
      if (!t) return not_finite(key, value);
      (key == "from" ? q.from : q.to) = *t;
    } else if (key == "every") {
      if (!value.is_number_integer() || value.get<long long>() < 1 || value.get<long long>() > 1000000)
        return Error{reason::kInvalidValue, "every must be a whole number from 1 to 1000000, got " + value.dump()};
      q.every = std::size_t(value.get<long long>());
    } else {
      return Error{reason::kInvalidValue, "'" + key + "' is not a RecordedData field (from, to, every)"};
    }
  }
  if (q.from > q.to) return Error{reason::kInvalidValue, fmt::format("from {} s is after to {} s", q.from, q.to)};
  return q;
}

Result<std::optional<PoseVector>> reach_direction(const Json& arg) {
  if (arg.is_null()) return std::optional<PoseVector>{};
  if (!arg.is_object() || !arg.contains("direction") || !arg["direction"].is_array() || arg["direction"].size() != 6)
    return Error{reason::kInvalidValue, "Reach takes nothing, or {\"direction\": [6 numbers]} (mm, deg)"};
  PoseVector direction;
  for (int a = 0; a < 6; ++a) {
    auto n = finite_number(arg["direction"][a]);
    if (!n) return not_finite(fmt::format("direction[{}]", a), arg["direction"][a]);
    direction[a] = from_protocol(a, *n);
  }
  if (direction.norm() == 0) return Error{reason::kInvalidValue, "the direction is all zeros"};
  return std::optional<PoseVector>{direction};
}

Result<LegVector> leg_deltas_request(const Json& arg, const kin::Geometry& g) {
  if (!arg.is_array() || arg.size() != 6)
    return Error{reason::kInvalidValue, "MoveLegs takes six leg deltas (mm, as leg_deltas reads them), got " + arg.dump()};
  LegVector legs;
  std::string beyond;
  for (int i = 0; i < 6; ++i) {
    auto n = finite_number(arg[i]);
    if (!n) return not_finite(fmt::format("leg {}", i + 1), arg[i]);
    legs[i] = *n;
    if (*n > g.stroke_max[i] || *n < g.stroke_min[i])
      beyond += fmt::format("{}leg {} delta {} mm is outside its stroke [{}, {}] mm", beyond.empty() ? "" : "; ", i + 1,
                            *n, g.stroke_min[i], g.stroke_max[i]);
  }
  if (!beyond.empty()) return Error{reason::kOutOfRange, beyond};
  return legs;
}

Result<double> leg_limit_value(const Json& value, const LegLimitRange& r) {
  const auto n = finite_number(value);
  if (!n) return not_finite(r.attribute, value);
  const bool speed = std::string(r.unit) == "mm/s";
  if (*n < r.min)
    return Error{reason::kOutOfRange,
                 fmt::format("{} = {:g} {} is below the minimum {:g} {} ({:g} motor steps/s{}, well above the "
                             "controller's granularity)",
                             r.attribute, *n, r.unit, r.min, r.unit, r.min_steps, speed ? "" : "^2")};
  if (*n > r.max)
    return Error{reason::kOutOfRange, fmt::format("{} = {} {} is above the leg limit {} {}", r.attribute, *n, r.unit, r.max, r.unit)};
  return *n;
}

}  // namespace hexapod::dev
