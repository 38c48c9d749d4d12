#include "axis_moves.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>

#include "device_parts.hpp"
#include "motion_commands.hpp"

namespace hexapod::dev {

double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::array<bool, 6> changed_axes(const DeviceParts& d, const Pose& from, const Pose& to) {
  const PoseVector change = d.place.axes_of(to).vector() - d.place.axes_of(from).vector();
  std::array<bool, 6> out{};
  for (int a = 0; a < 6; ++a) out[a] = std::abs(change[a]) > 1e-6 * d.config.axes[a].resolution;
  return out;
}

const Pose& written_target(const DeviceParts& d) { return d.moves.pending() ? d.moves.pending()->target : d.place.pose(); }

namespace {

bool names_every_axis(const AxisRequest& request) {
  for (const auto& v : request.values)
    if (!v) return false;
  return true;
}

// `target` checked whole, as the move to it would meet it: the machine's checks and the
// user limits, then the plan from the present pose. The plan, described, or every reason.
Result<MoveStart> checked_plan(const DeviceParts& d, const Pose& target) {
  const TargetCheck checked = check_target(d.reach(), target);
  if (!checked.check.reachable) return with_reach(d.reach(), out_of_range(checked.check), target);
  return d.supervisor.preview(d.estimate(), target, d.place.pivot(), d.settings.speed, d.settings.acceleration);
}

// The set point is `target` already and the platform stands there: within each axis'
// static threshold, all a move to it could bring (on the M3, the axis resolution).
// `as_read`: the set point equal as a client reads it, on the readings' grid (a tenth of
// the resolution), so that writing back the value read moves nothing; else (a relative
// request, which asks for a change however small) equal to a millionth of it.
std::optional<std::string> nothing_to_move(const DeviceParts& d, const Pose& target, bool as_read) {
  const PoseVector set = d.place.axes_of(d.place.pose()).vector(), to = d.place.axes_of(target).vector(),
                   at = d.place.axes_of(d.estimate().pose).vector();
  const PoseVector& within = d.supervisor.static_thresholds().pose;
  for (int a = 0; a < 6; ++a) {
    const bool same = as_read ? d.readout.axis(a, to[a]) == d.readout.axis(a, set[a])
                              : std::abs(to[a] - set[a]) <= 1e-6 * d.config.axes[a].resolution;
    if (!same || std::abs(at[a] - to[a]) > within[a]) return std::nullopt;
  }
  return "nothing to move: the platform is at " + d.readout.pose(d.place, target).dump() +
         " already (within the static thresholds)";
}

// At rest: the move waits kMergeQuiet_s for writes of other axes to join it. `joining`:
// the window was open already.
Result<Json> merge(DeviceParts& d, const Pose& target, bool joining) {
  auto planned = checked_plan(d, target);
  if (!planned) return planned.error();
  // A Stop on its way to the drive (stop_now): this write came before it lands.
  if (d.fence.stops_in_flight.load() > 0)
    return Error{reason::kNotAllowed, "not started: a Stop or Abort came first"};
  const double now = steady_now_s();
  PendingMove move = joining ? *d.moves.pending() : PendingMove{};
  if (!joining) move.first_write_s = now;
  move.target = target;
  move.last_write_s = now;
  move.stops_when_written = d.fence.stops_sent.load();
  move.deferred = false;
  d.moves.hold(move);
  d.moves.set_moving(changed_axes(d, d.place.pose(), target));
  Json reply = move_reply(d, planned.value(), target);
  const double starts_in = std::min(kMergeQuiet_s, kMergeLongest_s - (now - move.first_write_s));
  reply["merged"] = joining;
  reply["starts_in_s"] = starts_in;
  // The message and the status say what the move will be, as for a move that starts at
  // once (the same words as the status once it runs); the window is a field of its own.
  reply["window"] = fmt::format("starts in {:.0f} ms: axis writes until then join this move", starts_in * 1e3);
  d.status.set(DevState::MOVING, in_user_frame(d.place, planned.value().description, target));
  return reply;
}

bool any(const std::array<bool, 6>& axes) {
  for (bool a : axes)
    if (a) return true;
  return false;
}

// During a straight move: the written axes replace the move's (the set point is its target).
Result<Json> retarget(DeviceParts& d, const Pose& target) {
  if (!any(changed_axes(d, d.place.pose(), target)))
    return Json{{"message", "nothing changed: " + d.readout.pose(d.place, target).dump() +
                                " is already the target of the move in progress"},
                {"moved", false}};
  const TargetCheck checked = check_target(d.reach(), target);
  if (!checked.check.reachable) return with_reach(d.reach(), out_of_range(checked.check), target);
  auto started = d.supervisor.retarget(d.estimate(), target);
  if (!started) return started.error();
  Json reply = move_reply(d, started.value(), target);  // before the set point moves: it names the change
  reply["retargeted"] = true;
  d.moves.add_moving(changed_axes(d, d.place.pose(), target));
  d.place.set(target);
  d.status.set(DevState::MOVING, in_user_frame(d.place, started.value().description, target));
  return reply;
}

// With `defer` on: the target is only noted, checked as a move to it would be (machine
// and user limits; the plan is made when the move starts, from where the platform is then).
Result<Json> defer_target(DeviceParts& d, const Pose& target) {
  if (auto refusal = d.status.refusal(Gate::place)) return *refusal;
  const TargetCheck checked = check_target(d.reach(), target);
  if (!checked.check.reachable) return with_reach(d.reach(), out_of_range(checked.check), target);
  PendingMove move = d.moves.pending().value_or(PendingMove{});
  move.target = target;
  move.deferred = true;
  move.stops_when_written = d.fence.stops_sent.load();
  d.moves.hold(move);
  const Json pose = d.readout.pose(d.place, target);
  return Json{{"message", "deferred: the pending target is now " + pose.dump() + "; write defer false to move there"},
              {"deferred", true},
              {"moved", false},
              {"pending_target", pose}};
}

// A target to go to now (a closed window's, the deferred one as defer goes off): a
// retarget during a straight move, else a move from rest.
Result<Json> go_now(DeviceParts& d, const Pose& target) {
  if (d.status.moving() && d.supervisor.retargetable()) return retarget(d, target);
  if (auto refusal = motion_refusal(d)) return *refusal;
  if (auto nothing = nothing_to_move(d, target, /*as_read=*/true)) return Json{{"message", *nothing}, {"moved", false}};
  return start_move_now(d, target);
}

}  // namespace

Result<Json> move_axes(DeviceParts& d, const Json& argument, bool relative, AxisWrite how) {
  auto request = axis_request(argument, relative, d.config.workspace);
  if (!request) return request.error();
  const Pose target = d.place.target_of(request.value(), written_target(d));
  if (d.moves.deferring()) return defer_target(d, target);
  if (d.moves.pending()) return merge(d, target, /*joining=*/true);
  if (d.status.moving() && d.supervisor.retargetable()) return retarget(d, target);
  if (auto refusal = motion_refusal(d)) return *refusal;
  if (auto nothing = nothing_to_move(d, target, /*as_read=*/!relative))
    return Json{{"message", *nothing}, {"moved", false}};
  // A whole pose has no companions to wait for.
  if (how == AxisWrite::at_once || names_every_axis(request.value())) return start_move_now(d, target);
  return merge(d, target, /*joining=*/false);
}

Status write_defer(DeviceParts& d, bool on) {
  if (on) {
    // A merge window still open waits for defer to go off instead: nothing started yet.
    if (d.moves.pending() && !d.moves.pending()->deferred) {
      PendingMove move = *d.moves.pending();
      move.deferred = true;
      d.moves.hold(move);
      if (d.supervisor.phase() == Phase::idle) {
        d.moves.at_rest();
        d.status.set(d.idle_state(), "deferred: the move had not begun; write defer false to start it");
      }
    }
    d.moves.set_defer(true);
    return ok_status();
  }
  if (!d.moves.pending() || !d.moves.pending()->deferred) {
    d.moves.set_defer(false);
    return ok_status();
  }
  // Off: one move to the deferred target, at once (nothing is left to wait for). Refused,
  // defer stays on and the pending target is kept: nothing the user wrote is lost.
  const PendingMove move = *d.moves.pending();
  d.moves.forget_pending();
  auto started = go_now(d, move.target);
  if (!started) {
    d.moves.hold(move);
    Error refusal = started.error();
    refusal.desc = "the deferred move did not start: " + refusal.desc + " (defer stays on, the pending target is kept)";
    return refusal;
  }
  d.moves.set_defer(false);
  return ok_status();
}

void start_due_move(DeviceParts& d) {
  if (!d.moves.due(steady_now_s()) || d.supervisor.phase() != Phase::idle) return;
  const PendingMove move = *d.moves.take();
  // The state says MOVING since the first write: the window's move starts as MoveTo would.
  if (!d.status.moving()) return;  // a fault or Init came: it never starts
  if (move.stops_when_written != d.fence.stops_sent.load()) {
    d.moves.at_rest();
    d.status.set(d.idle_state(), "not begun: a Stop or Abort came before the move started; nothing moved");
    return;
  }
  std::optional<Error> refusal;
  if (!d.latest.valid()) refusal = Error{reason::kNotAllowed, "the pose estimate is INVALID: no move can be planned"};
  auto started = refusal ? Result<Json>(*refusal) : start_move_now(d, move.target);
  if (!started) {
    d.moves.at_rest();
    const std::string why = "the move to " + d.readout.pose(d.place, move.target).dump() +
                            " could not start: " + started.error().desc + ". Nothing moved";
    spdlog::error("{}: {}", d.options.name, why);
    d.status.set(DevState::ALARM, why);
  }
}

bool cancel_pending(DeviceParts& d) {
  if (!d.moves.take()) return false;
  if (d.supervisor.phase() == Phase::idle) d.moves.at_rest();
  return true;
}

}  // namespace hexapod::dev
