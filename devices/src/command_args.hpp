#pragma once
// The hexapod device's command arguments, from the protocol's JSON to typed requests,
// in one place: each refusal names the field, the value and the limit, and nothing
// else is checked here but what the argument says on its own (the device checks
// against the platform: ranges, user limits, the state). Pure functions; fuzzed by
// fuzz/json_request_fuzz.cpp.
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "device_values.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/workspace.hpp"
#include "hexapod/motion/trajectory.hpp"

namespace hexapod::dev {

// A value beyond this (mm or deg) is no position of any hexapod: refused by name
// before any unit conversion can turn it into inf.
inline constexpr double kAbsurdCoordinate = 1e6;

// Axes and values as given, {"x": 1, "z": -2} or [x, y, z, theta, phi, psi] (mm, deg,
// user frame): absolute values, or deltas (relative; with "frame": "object" along and
// about the object's own axes).
struct AxisRequest {
  std::array<std::optional<double>, 6> values{};  // mm, deg; an axis left out: unset
  bool relative = false;
  bool in_object = false;  // relative, in the object frame
};
// `ranges` (mm, rad) name the axis range in the refusal of an absurd value.
Result<AxisRequest> axis_request(const Json& arg, bool relative, const kin::WorkspaceLimits& ranges);

// Trajectory's {points: [...], speed} or {points, times}, optional overshoot_tolerance.
struct TrajectoryRequest {
  std::vector<AxisRequest> points;  // absolute; an axis left out keeps the previous point's value
  motion::TrajectoryTiming timing;
  motion::TrajectoryShape shape;
};
inline constexpr std::size_t kMaxTrajectoryPoints = 1000;
Result<TrajectoryRequest> trajectory_request(const Json& arg, const kin::WorkspaceLimits& ranges);

// FlyScan's {axes: {axis: [start, end]}, intervals, time, output, pulse_width}.
struct FlyScanArgs {
  Json axes = Json::object();  // as asked: {axis: [start, end]} (mm, deg)
  AxisRequest first, last;     // the line's ends (the other axes at the set point)
  int intervals = 0;           // triggers = intervals + 1
  double interval_s = 0;       // s per interval
  TriggerPlan output;          // output number and pulse width (no times yet)
};
Result<FlyScanArgs> fly_scan_args(const Json& arg, const kin::WorkspaceLimits& ranges);

// Record's {on: bool, clear: bool}.
struct RecordArgs {
  std::optional<bool> on;
  bool clear = false;
};
Result<RecordArgs> record_args(const Json& arg);

// RecordedData's {from: s, to: s, every: n}, all optional (null: all of them).
struct RecorderQuery {
  double from = -std::numeric_limits<double>::infinity();  // s, drive clock
  double to = std::numeric_limits<double>::infinity();     // s, drive clock
  std::size_t every = 1;
};
Result<RecorderQuery> recorder_query(const Json& arg);

// Reach's argument: null, or {direction: [6 numbers]} (mm, deg) as internal units (mm, rad).
Result<std::optional<PoseVector>> reach_direction(const Json& arg);

// MoveLegs' six leg deltas (mm), each within its stroke.
Result<LegVector> leg_deltas_request(const Json& arg, const kin::Geometry& geometry);

// A leg speed or acceleration limit: finite, within [min, max] (`unit`); the minimum is
// `min_steps` motor steps/s (or /s^2) in the refusal.
struct LegLimitRange {
  const char* attribute;  // "velocity" or "acceleration"
  const char* unit;       // "mm/s" or "mm/s^2"
  double min, max;        // in `unit`
  double min_steps;       // steps/s or steps/s^2
};
Result<double> leg_limit_value(const Json& value, const LegLimitRange& range);

}  // namespace hexapod::dev
