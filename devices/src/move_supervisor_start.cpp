// Starting and planning a supervised move: where the plan starts from, the plan, the
// limit-switch checks before it runs, the drive's start, and what a running plan's
// clock says. The closed loop that follows is in move_supervisor.cpp.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>

#include "hexapod/devices/move_supervisor.hpp"
#include "limit_switches.hpp"
#include "move_checks.hpp"
#include "plan_adapter.hpp"
#include "supervised_move.hpp"

namespace hexapod::dev {

namespace {
// What every plan of the supervisor is made from: the move asked for, with the lash
// state and the motor steps of `now`.
plan::Request supervised_plan_request(const BacklashTracker& backlash, const Estimate& now, const kin::Pose& from,
                                      const kin::Pose& to, const kin::Vec3& pivot, double speed, double acceleration) {
  return {.from = from,
          .to = to,
          .pivot = pivot,
          .speed = speed,
          .acceleration = acceleration,
          .last_direction = backlash.last_direction(),
          .band = backlash.band(),
          .motor_steps = now.legs.motor_steps};
}
}  // namespace

kin::Pose MoveSupervisor::plan_start(const Estimate& now) const {
  // A platform that ended a hair past an axis limit (inside the static threshold) must
  // not be stuck there: the plan starts from the limit, the closed loop absorbs the rest.
  kin::PoseVector from = now.pose.vector();
  for (int ax = 0; ax < 6; ++ax) {
    const auto& range = config_.workspace.axes[ax];
    if (from[ax] > range.max && from[ax] - range.max <= static_.pose[ax]) from[ax] = range.max;
    if (from[ax] < range.min && range.min - from[ax] <= static_.pose[ax]) from[ax] = range.min;
  }
  return kin::Pose::from_vector(from);
}

Result<MoveStart> MoveSupervisor::preview(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot,
                                           double speed, double acceleration) const {
  auto p =
      plan::make(config_, supervised_plan_request(backlash_, now, plan_start(now), target, pivot, speed, acceleration));
  if (!p) return p.error();
  if (auto refusal = switches::refusal(now.legs, plan::directions(*p.value()))) return Error{reason::kOutOfRange, *refusal};
  MoveStart start;
  start.plan = plan::to_json(*p.value());
  start.description =
      fmt::format("moving to {} in {}", checks::pose_text(target), clock_.duration_text(plan::duration(*p.value())));
  return start;
}

Result<double> MoveSupervisor::feasibility(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot,
                                           double speed, double acceleration) const {
  auto p =
      plan::make(config_, supervised_plan_request(backlash_, now, plan_start(now), target, pivot, speed, acceleration));
  if (!p) return p.error();
  return plan::duration(*p.value());
}

Result<MoveStart> MoveSupervisor::launch(const Estimate& now, const kin::Pose& target) {
  SupervisedMove& a = *active_;
  const kin::Pose from = plan_start(now);
  auto p = plan::make(config_, supervised_plan_request(backlash_, now, from, target, a.pivot, a.speed, a.acceleration));
  if (!p) return p.error();
  return run(now, p.value(), from, target);
}

Result<MoveStart> MoveSupervisor::run(const Estimate& now, plan::PlanPtr plan, const kin::Pose& from,
                                      const kin::Pose& target) {
  SupervisedMove& a = *active_;
  if (!a.line_known && !a.homing && !a.prepared_curve) {
    a.line_from = from;
    a.line_known = true;
  }
  if (auto refusal = switches::refusal(now.legs, plan::directions(*plan))) return Error{reason::kOutOfRange, *refusal};
  const DriveResult r = drive_.execute(*plan);
  if (!r.ok()) return Error{reason::kDriveError, std::string("the drive refused the move: ") + r.message};
  LegReadings after;
  a.start_time = drive_.read(after).ok() ? after.time : now.legs.time;
  if (std::isnan(a.command_time)) a.command_time = a.start_time;
  a.plan = std::move(plan);
  ++plans_executed_;
  a.switch_active_at_start = switches::active(now.legs);
  backlash_.note_plan(*a.plan);
  // The move home runs under the homing sequence: the phase stays Phase::homing.
  if (phase_ != Phase::homing) phase_ = Phase::executing;
  MoveStart start;
  start.plan = plan::to_json(*a.plan);
  start.description =
      fmt::format("moving to {} in {}", checks::pose_text(target), clock_.duration_text(plan::duration(*a.plan)));
  return start;
}

Result<MoveStart> MoveSupervisor::start_move(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot,
                                             double speed, double acceleration) {
  if (phase_ != Phase::idle) return Error{reason::kNotAllowed, fmt::format("busy ({})", to_string(phase_))};
  active_ = std::make_unique<SupervisedMove>();
  active_->target = target;
  active_->pivot = pivot;
  active_->speed = speed;
  active_->acceleration = acceleration;
  return counted(launch(now, target));
}

bool MoveSupervisor::retargetable() const {
  if (!active_ || active_->prepared || active_->homing) return false;
  // Not while recovering: its retry first checks that the platform is still on the line
  // (a leg that does not follow its motor): a new target would skip that check.
  return phase_ == Phase::executing || phase_ == Phase::settling || phase_ == Phase::retargeting;
}

Result<MoveStart> MoveSupervisor::retarget(const Estimate& now, const kin::Pose& target) {
  if (!retargetable()) return Error{reason::kNotAllowed, fmt::format("no straight move to retarget ({})", to_string(phase_))};
  SupervisedMove& a = *active_;
  // Checked whole before anything changes: the plan the move will run once the legs
  // stand, from about here (the braking ends within a few um of the present pose).
  const kin::Pose from = plan_start(now);
  auto p = plan::make(config_, supervised_plan_request(backlash_, now, from, target, a.pivot, a.speed, a.acceleration));
  if (!p) return p.error();
  // Executing or correcting: brake. Retargeting: the legs are braking already.
  if (phase_ == Phase::executing || phase_ == Phase::settling) {
    const DriveResult r = drive_.stop();
    if (!r.ok()) return Error{reason::kDriveError, "the legs could not be stopped for the new target: " + r.message};
  }
  a.target = target;
  a.line_known = false;  // the new line starts where the legs come to rest
  a.corrections = 0;
  a.settle_start = std::numeric_limits<double>::quiet_NaN();
  a.braked_plan_time = std::numeric_limits<double>::quiet_NaN();
  phase_ = Phase::retargeting;
  ++a.retargets;
  ++counters_.retargets;
  MoveStart start;
  start.plan = plan::to_json(*p.value());
  // No duration: the new line starts where the braking ends, which the plan above does not know.
  start.description =
      fmt::format("retargeting: braking along the present line, then on from rest to {}", checks::pose_text(target));
  spdlog::info("{}: {}", options_.name, start.description);
  return start;
}

motion::PlanRequest MoveSupervisor::path_request(const Estimate& now, const kin::Vec3& pivot, double speed,
                                                 double acceleration) const {
  const kin::Pose from = plan_start(now);
  return plan::to_request(supervised_plan_request(backlash_, now, from, from, pivot, speed, acceleration));
}

Result<MoveStart> MoveSupervisor::start_path(const Estimate& now, const kin::Vec3& pivot, double speed,
                                             double acceleration, const PathPlanner& planner, bool straight,
                                             std::vector<double> via_times) {
  if (phase_ != Phase::idle) return Error{reason::kNotAllowed, fmt::format("busy ({})", to_string(phase_))};
  const kin::Pose from = plan_start(now);
  auto planned = planner(from, path_request(now, pivot, speed, acceleration));
  if (!planned) return planned.error();
  active_ = std::make_unique<SupervisedMove>();
  SupervisedMove& a = *active_;
  const kin::Pose target = planned.value()->to;
  a.target = target;
  a.pivot = pivot;
  a.speed = speed;
  a.acceleration = acceleration;
  a.prepared = true;
  a.prepared_curve = !straight;
  a.via_times = std::move(via_times);
  a.via_errors.assign(a.via_times.size(), {});
  return counted(run(now, planned.value(), from, target));
}

Result<MoveStart> MoveSupervisor::counted(Result<MoveStart> started) {
  if (!started) {
    active_.reset();
    phase_ = Phase::idle;
    return started.error();
  }
  ++counters_.moves;
  spdlog::info("{}: {}", options_.name, started.value().description);
  return started;
}

std::optional<kin::Pose> MoveSupervisor::target() const {
  if (!active_) return std::nullopt;
  return active_->target;
}

std::optional<double> MoveSupervisor::running_plan_time(const Estimate& e) const {
  if (!active_ || !active_->plan ||
      (phase_ != Phase::executing && phase_ != Phase::stopping && phase_ != Phase::retargeting))
    return std::nullopt;
  return plan_clock(e);
}

std::optional<kin::Pose> MoveSupervisor::reference_pose(const Estimate& e) const {
  const std::optional<double> t = running_plan_time(e);
  if (!t) return std::nullopt;
  return plan::reference_pose(*active_->plan, *t);
}

}  // namespace hexapod::dev
