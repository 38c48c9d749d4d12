#include "motion_commands.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>

#include "device_parts.hpp"
#include "axis_moves.hpp"
#include "hexapod/kinematics/forward.hpp"
#include "plan_adapter.hpp"

namespace hexapod::dev {

// The supervisor's "moving to (pose) in T" names the platform about the pivot; a
// person reads the axes: the same sentence with the target in the user frame.
std::string in_user_frame(const SetPoint& place, const std::string& description, const Pose& target) {
  const auto open = description.find("to (");
  const auto end = description.find(')', open == std::string::npos ? 0 : open);
  if (open == std::string::npos || end == std::string::npos) return description;
  const PoseVector v = place.axes_of(target).vector();
  auto clean = [](double x, int decimals) { return std::abs(x) < 0.5 * std::pow(10.0, -decimals) ? 0.0 : x; };
  return description.substr(0, open) +
         fmt::format("to ({:.4f}, {:.4f}, {:.4f} mm, {:.6f}, {:.6f}, {:.6f} deg)", clean(v[0], 4), clean(v[1], 4),
                     clean(v[2], 4), clean(kin::rad_to_deg(v[3]), 6), clean(kin::rad_to_deg(v[4]), 6),
                     clean(kin::rad_to_deg(v[5]), 6)) +
         description.substr(end + 1);
}

namespace {

// The axes whose requested change is below what the axis resolves: such a move runs
// (the closed loop still brings the platform inside the static thresholds) but the
// caller should know that the change itself cannot be seen. Empty when none.
std::string below_resolution(const DeviceParts& d, const Pose& target) {
  // In the user frame: the axes the user moved, not the platform's about the pivot.
  const PoseVector change = d.place.axes_of(target).vector() - d.place.axes_of(d.place.pose()).vector();
  std::string axes;
  for (int a = 0; a < 6; ++a) {
    const double c = std::abs(change[a]);
    const double resolution = d.config.axes[a].resolution;
    // An axis not asked to change may differ by the rounding of the frames' conversion.
    if (c < 1e-6 * resolution || c >= 0.5 * resolution) continue;
    const bool angular = kin::is_angular(a);
    axes += fmt::format("{}{} {:.3g} {} (resolution {:.3g} {})", axes.empty() ? "" : ", ", kin::kAxisNames[a],
                        c * 1e3 * (angular ? 1e3 : 1), angular ? "urad" : "um", resolution * 1e3 * (angular ? 1e3 : 1),
                        angular ? "urad" : "um");
  }
  return axes.empty() ? "" : "the change is below the axis resolution: " + axes;
}

// CheckMove's answer for a reachable target: whether it can start now, and how long
// it takes; a plan the limits in force refuse makes the target unreachable now.
void add_plan_answer(const DeviceParts& d, const Pose& target, Json& out) {
  if (auto refusal = motion_refusal(d)) {
    out["can_start_now"] = false;
    out["refusal"] = refusal->desc;
  } else if (auto planned = d.supervisor.feasibility(d.estimate(), target, d.place.pivot(), d.settings.speed,
                                                      d.settings.acceleration)) {
    out["can_start_now"] = true;
    out["duration_s"] = planned.value();
  } else {
    out["reachable"] = false;
    out["can_start_now"] = false;
    out["reasons"].push_back(planned.error().desc);
    out["details"].push_back(
        {{"violation", "plan"}, {"index", -1}, {"value", nullptr}, {"limit", nullptr}, {"unit", ""}});
  }
}

}  // namespace

std::optional<Error> motion_refusal(const DeviceParts& d, bool allow_unhomed) {
  if (auto refusal = d.status.refusal(Gate::motion)) return refusal;
  if (!allow_unhomed && !d.homed())
    return Error{reason::kNotHomed, "the platform is not homed (leg positions unknown): send Home first"};
  if (d.latest.have && !d.estimate_since_recovery())
    return Error{reason::kNotAllowed,
                 "no reading of the legs since the last Init or Reset yet: send the command again in a moment"};
  if (!d.latest.valid())
    return Error{reason::kNotAllowed, std::string("the pose estimate is INVALID (forward kinematics ") +
                                          std::string(kin::to_string(d.estimate().status)) +
                                          "): no move can be planned"};
  return std::nullopt;
}

Json move_reply(const DeviceParts& d, const MoveStart& start, const Pose& target) {
  Json reply = start.to_json();
  reply["message"] = in_user_frame(d.place, start.description, target);
  reply["target"] = d.readout.pose(d.place, target);
  reply["machine_target"] = d.readout.machine_pose(d.place, target);
  const std::string below = below_resolution(d, target);
  if (!below.empty()) {
    reply["warning"] = below;
    reply["message"] = reply["message"].get<std::string>() + "; warning: " + below;
  }
  return reply;
}

Result<Json> start_move_now(DeviceParts& d, const Pose& target) {
  const TargetCheck checked = check_target(d.reach(), target);
  if (!checked.check.reachable) return with_reach(d.reach(), out_of_range(checked.check), target);
  auto started = d.supervisor.start_move(d.estimate(), target, d.place.pivot(), d.settings.speed, d.settings.acceleration);
  if (!started) return started.error();
  Json reply = move_reply(d, started.value(), target);  // before the set point moves: it names the change
  d.moves.set_moving(changed_axes(d, d.place.pose(), target));
  d.place.set(target);
  d.status.set(DevState::MOVING, in_user_frame(d.place, started.value().description, target));
  if (reply.contains("warning")) spdlog::warn("{}: {}", d.options.name, reply["warning"].get<std::string>());
  return reply;
}

Result<Json> move_to(DeviceParts& d, const Pose& target) {
  if (auto refusal = motion_refusal(d)) return *refusal;
  return start_move_now(d, target);
}

Result<Json> check_move(const DeviceParts& d, const Json& argument) {
  auto request = axis_request(argument, false, d.config.workspace);
  if (!request) return request.error();
  const Pose target = d.place.target_of(request.value(), d.place.pose());
  const TargetCheck checked = check_target(d.reach(), target);
  Json out = check_json(checked.check);
  // Which limit: the machine's (checked first) or the user's (user_limits).
  for (std::size_t i = 0; i < checked.check.reasons.size(); ++i)
    out["details"][i]["limit_kind"] = i < checked.machine_reasons ? "machine" : "user";
  if (checked.check.reachable) add_plan_answer(d, target, out);
  out["leg_deltas_mm"] = legs_json(checked.check.leg_deltas);
  return out;
}

Result<Json> goto_position(DeviceParts& d, const Json& argument) {
  if (!argument.is_string()) return Error{reason::kInvalidValue, "GotoPosition takes a name, got " + argument.dump()};
  const std::string name = argument.get<std::string>();
  const StoredPosition* stored = d.positions.find(name);
  if (!stored)
    return Error{reason::kInvalidValue, "no position '" + name + "' (stored: " + d.positions.names() + ")"};
  if (auto refusal = motion_refusal(d)) return *refusal;
  const kin::Frames& saved_in = stored->frames;
  const Pose there = d.place.about_our_pivot(kin::platform_from_axes(saved_in, stored->axes), saved_in.pivot());
  auto reply = move_to(d, there);
  if (reply && saved_in != d.place.frames()) {
    reply.value()["converted"] = "saved in other frames: the same place of the platform, now " +
                                 d.readout.pose(d.place, there).dump() + " in the present frames";
    spdlog::info("{}: position '{}' was saved in other frames: going to the same place of the platform", d.options.name,
                 name);
  }
  return reply;
}

// For the engineer who replaces a strut (ESRF's MoveActuators): the legs to lengths
// of one's own, reached as a move to the pose they make, with every check of a move.
Result<Json> move_legs(DeviceParts& d, const Json& argument) {
  if (auto refusal = motion_refusal(d)) return *refusal;
  auto legs = leg_deltas_request(argument, d.config.geometry);
  if (!legs) return legs.error();
  const kin::ForwardResult pose = kin::forward_from_deltas(d.config.geometry, legs.value(), d.place.pose(), d.place.pivot());
  if (!pose.ok())
    return Error{reason::kOutOfRange,
                 fmt::format("no pose of the platform has these leg deltas {} mm (forward kinematics: {})",
                             argument.dump(), kin::to_string(pose.status))};
  return move_to(d, pose.pose);
}

// Trajectory: one continuous motion through every point (motion::plan_trajectory),
// supervised as a move; the move attribute's via_points say how close it passed each.
Result<Json> start_trajectory(DeviceParts& d, const Json& argument) {
  if (auto refusal = motion_refusal(d)) return *refusal;
  auto request = trajectory_request(argument, d.config.workspace);
  if (!request) return request.error();
  std::vector<Pose> points;
  Pose previous = d.place.pose();
  for (std::size_t k = 0; k < request.value().points.size(); ++k) {
    const Pose point = d.place.target_of(request.value().points[k], previous);
    const auto beyond = user_limit_reasons(d.reach(), point);
    if (!beyond.empty()) return Error{reason::kOutOfRange, fmt::format("point {}: {}", k + 1, beyond.front().text)};
    points.push_back(point);
    previous = point;
  }
  const auto& timing = request.value().timing;
  const auto& shape = request.value().shape;
  const auto planner = [&](const Pose& from,
                           const motion::PlanRequest& base) -> Result<std::shared_ptr<const motion::MovePlan>> {
    std::vector<Pose> path{from};
    path.insert(path.end(), points.begin(), points.end());
    motion::PlanRequest plan_request = base;
    plan_request.mode = motion::ExecutionMode::pvt;
    motion::PlanResult planned = motion::plan_trajectory(d.config, path, timing, plan_request, shape);
    if (!planned.ok()) return plan::refusal(planned.status, planned.reasons);
    return std::shared_ptr<const motion::MovePlan>(std::make_shared<motion::MovePlan>(std::move(planned.plan)));
  };
  // The via times come from the plan; a first planning gives them (and every refusal)
  // before anything moves; start_path plans again from the same start.
  const double speed = d.settings.speed, acceleration = d.settings.acceleration;
  auto dry = planner(d.supervisor.path_start(d.estimate()),
                     d.supervisor.path_request(d.estimate(), d.place.pivot(), speed, acceleration));
  if (!dry) return dry.error();
  std::vector<double> vias;
  for (std::size_t j = 1; j < dry.value()->via.size(); ++j) vias.push_back(dry.value()->via[j].time_s);
  auto started =
      d.supervisor.start_path(d.estimate(), d.place.pivot(), speed, acceleration, planner, /*straight=*/false, vias);
  if (!started) return started.error();
  std::array<bool, 6> changing{};
  Pose before = d.place.pose();
  for (const Pose& point : points) {
    const auto changed = changed_axes(d, before, point);
    for (int a = 0; a < 6; ++a) changing[a] = changing[a] || changed[a];
    before = point;
  }
  d.moves.set_moving(changing);
  d.place.set(points.back());
  const std::string text = fmt::format("trajectory through {} points in {:.3f} s", points.size(), dry.value()->duration_s);
  d.status.set(DevState::MOVING, text);
  Json reply = started.value().to_json();
  reply["message"] = text;
  reply["via_times_s"] = vias;
  return reply;
}

Result<Json> start_homing(DeviceParts& d) {
  if (auto refusal = motion_refusal(d, /*allow_unhomed=*/true)) {
    // In ALARM (a limit switch) homing is the way out: only the state's refusals hold.
    if (refusal->reason != reason::kNotAllowed || d.status.state() != DevState::ALARM) return *refusal;
  }
  auto started = d.supervisor.start_homing(d.estimate(), d.place.pivot(), d.settings.speed, d.settings.acceleration);
  if (!started) return started.error();
  d.place.set(kin::Pose{});  // homing ends at the home pose
  d.moves.all_moving();       // the legs go to their switches: every axis changes
  d.status.set(DevState::MOVING, started.value());
  return Json(started.value());
}

}  // namespace hexapod::dev
