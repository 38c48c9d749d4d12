#pragma once
// What the platform can reach: a target's machine checks (strokes, joints, workspace,
// axis ranges) and the user's limits, and how far each axis can go from the set point.
// Pure functions over the configuration, the set point and the user limits.
#include <cstddef>
#include <vector>

#include "device_values.hpp"
#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/user_limits.hpp"
#include "hexapod/kinematics/workspace.hpp"
#include "set_point.hpp"

namespace hexapod::dev {

struct ReachView {
  const config::HexapodConfig& config;
  const SetPoint& place;
  const UserLimits& limits;
};

// A target's check as a move from the set point meets it: the machine's reasons first
// (`machine_reasons` of them), then the user limits'.
struct TargetCheck {
  kin::PoseCheck check;
  std::size_t machine_reasons = 0;
};
TargetCheck check_target(const ReachView& view, const Pose& target);

// The user limits the axes of `target` (about the pivot) break, each in words.
std::vector<kin::Reason> user_limit_reasons(const ReachView& view, const Pose& target);
// How far each axis of the set point is outside its user limit (user_limits.hpp).
AxisValues set_point_excess(const ReachView& view);

// Whether the axes `axes` (user frame, internal units) can be reached from the set
// point: the user's limits as a move from it judges them (`allowed`: its
// set_point_excess(), once for the many calls of a Reach) and every machine check.
bool reachable_axes(const ReachView& view, const PoseVector& axes, const AxisValues& allowed);
// The farthest t in [0, t_max] with `from + t * direction` reachable, from a
// reachable `from`: doubling out, then halving the bracket to `resolution` of t.
double reach_along(const ReachView& view, const PoseVector& from, const PoseVector& direction, double t_max,
                   double resolution, const AxisValues& allowed);
// Each axis' reachable interval from the set point with the other five fixed
// (protocol units), as far as the reachable set is one interval around it.
Json reach_intervals(const ReachView& view);
// A refusal of a move to `target` that also says how far each axis it changes could
// go from the set point (the other axes where they are).
Error with_reach(const ReachView& view, Error refusal, const Pose& target);

// {reachable, reasons, details} as CheckMove replies.
Json check_json(const kin::PoseCheck& check);
// The reasons as one out-of-range error.
Error out_of_range(const kin::PoseCheck& check);

}  // namespace hexapod::dev
