// The closed loop of a move: one supervision step per estimate, the checks while a plan
// runs, the stop-and-replan, the settling into the static thresholds, Stop, finish and
// fail, the homing sequence's hand-over, and the watch at rest. Starting and planning
// are in move_supervisor_start.cpp, the reports in move_supervisor_report.cpp.
#include "hexapod/devices/move_supervisor.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "hexapod/kinematics/inverse.hpp"
#include "limit_switches.hpp"
#include "move_checks.hpp"
#include "plan_adapter.hpp"
#include "supervised_move.hpp"

namespace hexapod::dev {

const char* to_string(Phase p) {
  switch (p) {
    case Phase::idle: return "idle";
    case Phase::executing: return "executing";
    case Phase::recovering: return "recovering";
    case Phase::settling: return "settling";
    case Phase::stopping: return "stopping";
    case Phase::retargeting: return "retargeting";
    case Phase::homing: return "homing";
  }
  return "idle";
}

MoveSupervisor::MoveSupervisor(const config::HexapodConfig& config, Drive& drive, SupervisorOptions options)
    : config_(config),
      drive_(drive),
      options_(std::move(options)),
      backlash_(config.legs),
      static_(config.static_thresholds),
      dynamic_(config.dynamic_thresholds) {}

MoveSupervisor::~MoveSupervisor() = default;

void MoveSupervisor::request_stop(bool abort) {
  if (phase_ == Phase::idle) return;
  ++(abort ? counters_.aborts : counters_.stops);
  if (active_) {
    active_->stop_is_abort = abort;
    active_->braked_plan_time = std::numeric_limits<double>::quiet_NaN();
  }
  if (active_ && active_->homing) active_->homing->end();
  phase_ = Phase::stopping;
}

void MoveSupervisor::abandon() {
  // Where the platform comes to rest is judged against this line once it stands.
  if (active_ && active_->line_known && phase_ != Phase::idle)
    abandoned_line_ = std::make_pair(active_->line_from, active_->target);
  phase_ = Phase::idle;
  active_.reset();
}

SupervisorOutcome MoveSupervisor::fail(const std::string& why, bool encoders_doubtful) {
  drive_.abort();
  if (encoders_doubtful) (void)drive_.set_positions_known(false);
  ++counters_.faults;
  spdlog::error("{}: FAULT: {}", options_.name, why);
  last_move_["result"] = "fault: " + why;
  phase_ = Phase::idle;
  active_.reset();
  SupervisorOutcome out = SupervisorOutcome::transition(DevState::FAULT, why);
  out.reconcile_set_point = true;
  out.hexapod_fault = true;
  return out;
}

SupervisorOutcome MoveSupervisor::finish(DevState state, const std::string& status, bool adopt) {
  if (active_ && active_->homing) active_->homing->end();  // the report names no step
  phase_ = Phase::idle;
  last_move_ = move_json();
  last_move_["result"] = status;
  active_.reset();
  SupervisorOutcome out = SupervisorOutcome::transition(state, status);
  out.reconcile_set_point = adopt;
  out.persist = true;
  return out;
}

std::optional<std::string> MoveSupervisor::standing_fault(const Estimate& e) const {
  return switches::fault(config_.legs, e.legs, drive_.positions_known());
}

SupervisorOutcome MoveSupervisor::step(const Estimate& e, DevState state) {
  clock_.note(e.legs.time, e.wall_time);
  if (active_ && e.legs.plan_time && (phase_ == Phase::stopping || phase_ == Phase::retargeting))
    active_->braked_plan_time = *e.legs.plan_time;
  if (phase_ == Phase::idle) return step_at_rest(e, state);
  SupervisorOutcome out = phase_ == Phase::homing ? step_homing(e) : step_motion(e);
  // A homing being stopped shows the Stop's status (the device's), not a homing step.
  if (!out.new_state && active_ && active_->homing && phase_ != Phase::stopping) {
    std::optional<HomePlanClock> home_plan;
    if (active_->plan) home_plan = HomePlanClock{plan_clock(e), plan::duration(*active_->plan)};
    out.progress = active_->homing->progress(e, home_plan, active_->corrections);
  }
  return out;
}

SupervisorOutcome MoveSupervisor::step_at_rest(const Estimate& e, DevState state) {
  // At rest: a switch that cannot be active is a fault; an active one is an alarm.
  if (state == DevState::FAULT || state == DevState::OFF || state == DevState::INIT) return {};
  if (auto f = standing_fault(e)) {
    ++counters_.faults;
    SupervisorOutcome out = SupervisorOutcome::transition(DevState::FAULT, *f);
    out.hexapod_fault = true;
    return out;
  }
  // MOVING with no move: a merge window (axis_moves.hpp), whose move checked the switches.
  if (state == DevState::MOVING) return {};
  if (auto alarm = switches::alarm_at_rest(e.legs, state, drive_.positions_known()))
    return SupervisorOutcome::transition(alarm->first, std::move(alarm->second));
  return {};
}

double MoveSupervisor::plan_clock(const Estimate& e) const {
  if (e.legs.plan_time) return *e.legs.plan_time;
  // Braked to rest, a Galil drive's sequence has ended and gives no plan time: the
  // braking's end stands, not the time since the plan started, which runs on past it.
  const bool braking = phase_ == Phase::stopping || phase_ == Phase::retargeting;
  if (braking && !std::isnan(active_->braked_plan_time)) return active_->braked_plan_time;
  return e.legs.time - active_->start_time;
}

SupervisorOutcome MoveSupervisor::step_motion(const Estimate& e) {
  if (phase_ == Phase::stopping) {
    if (e.legs.any_moving()) return {};
    return step_stopping();
  }
  if (phase_ == Phase::retargeting) {
    if (e.legs.any_moving()) return {};
    return step_retargeted(e);
  }
  if (phase_ != Phase::recovering) {
    const auto directions = active_->plan ? plan::directions(*active_->plan) : std::array<int, 6>{};
    if (auto problem = switches::hit(e.legs, directions, active_->switch_active_at_start)) {
      drive_.abort();
      ++counters_.limit_hits;
      spdlog::warn("{}: {}", options_.name, *problem);
      return finish(DevState::ALARM, *problem, true);
    }
  }
  if (!e.valid()) {
    return fail(std::string("forward kinematics failed during the move (") + std::string(kin::to_string(e.status)) +
                "): the pose is unknown, motion stopped. Check the encoders, then Init");
  }
  switch (phase_) {
    case Phase::executing: return step_executing(e);
    case Phase::recovering: return step_recovering(e);
    case Phase::settling: return step_settling(e);
    default: return {};
  }
}

SupervisorOutcome MoveSupervisor::step_stopping() {
  const bool abort = active_->stop_is_abort;
  return finish(drive_.positions_known() ? DevState::ON : DevState::STANDBY,
                abort ? "aborted: all legs stopped at once" : "stopped: all legs decelerated together", true);
}

void MoveSupervisor::note_errors(const LegVector& leg_error, const kin::PoseVector& pose_error, double t) {
  SupervisedMove& a = *active_;
  for (int ax = 0; ax < 6; ++ax)
    a.max_dynamic_error[ax] = std::max(a.max_dynamic_error[ax], std::abs(pose_error[ax]) / config_.axes[ax].resolution);
  a.max_leg_error = std::max(a.max_leg_error, checks::leg_worst(leg_error));
  // The deviation where the path passes a point the caller asked for: at the first
  // estimate at or after its time.
  while (a.vias_passed < a.via_times.size() && t >= a.via_times[a.vias_passed]) {
    for (int ax = 0; ax < 6; ++ax)
      a.via_errors[a.vias_passed][ax] = std::abs(pose_error[ax]) / config_.axes[ax].resolution;
    ++a.vias_passed;
  }
}

SupervisorOutcome MoveSupervisor::step_executing(const Estimate& e) {
  SupervisedMove& a = *active_;
  const double t = plan_clock(e);
  const LegVector leg_error = e.legs.encoder - plan::reference_legs(*a.plan, t);
  const kin::PoseVector pose_error = e.pose.vector() - plan::reference_pose(*a.plan, t).vector();
  note_errors(leg_error, pose_error, t);
  if (auto v = checks::dynamic_violation(leg_error, pose_error, off_line(e), dynamic_))
    return on_violation(e, v->what, v->worst_leg, v->off_line);
  if (t >= plan::duration(*a.plan) && !e.legs.any_moving()) {
    phase_ = Phase::settling;
    a.settle_start = e.legs.time;
  }
  return {};
}

SupervisorOutcome MoveSupervisor::on_violation(const Estimate& e, const std::string& what, int worst_leg,
                                               bool off_line) {
  SupervisedMove& a = *active_;
  a.violation = what;
  a.violating_leg = worst_leg;
  if (a.prepared) {
    // A retry would be a straight move, not the path asked for: stop here.
    drive_.abort();
    if (off_line) return fail(leg_fault_text(e), true);
    return finish(DevState::ALARM,
                  fmt::format("{}: all legs stopped at once; a planned path is not retried. The platform is where it "
                              "stopped; move it from there",
                              a.violation),
                  true);
  }
  ++a.recoveries;
  ++counters_.dynamic_recoveries;
  // Every leg stops at once: a leg that does not follow its motor tilts the
  // platform for as long as the others travel on (a decelerated stop would let them).
  drive_.abort();
  if (off_line) return fail(leg_fault_text(e), true);
  if (a.recoveries > options_.max_correction_tries)
    return fail(fmt::format("{} again after {} stop-and-replan tries: leg {} does not follow its motor (stalled leg, "
                            "missed steps or encoder fault). Check leg {}, then Init and Home (the encoders may be "
                            "wrong, so the platform counts as not homed)",
                            a.violation, a.recoveries - 1, worst_leg + 1, worst_leg + 1),
                true);
  spdlog::warn("{}: {}: all legs stopped at once to re-plan (try {})", options_.name, a.violation, a.recoveries);
  phase_ = Phase::recovering;
  return {};
}

SupervisorOutcome MoveSupervisor::step_retargeted(const Estimate& e) {
  // At rest on the old line: the new line starts here.
  auto relaunched = launch(e, active_->target);
  if (!relaunched)
    return finish(DevState::ALARM,
                  "retargeting: stopped on the way, but the new target cannot be planned from where the platform "
                  "stopped: " + relaunched.error().desc + ". The platform is at rest there; move it from there",
                  true);
  return {};
}

SupervisorOutcome MoveSupervisor::step_recovering(const Estimate& e) {
  if (e.legs.any_moving()) return {};
  // A retry starts only from where the line passes: from anywhere else its own
  // straight line would not be the one the user asked for.
  if (off_line(e).first > 1.0) return fail(leg_fault_text(e), true);
  auto relaunched = launch(e, active_->target);
  if (!relaunched) return fail("re-planning after a stop failed: " + relaunched.error().desc);
  return {};
}

SupervisorOutcome MoveSupervisor::step_settling(const Estimate& e) {
  SupervisedMove& a = *active_;
  if (e.legs.any_moving()) return {};
  const LegVector target_legs = kin::leg_deltas(config_.geometry, a.target, a.pivot);
  const LegVector leg_error = e.legs.encoder - target_legs;
  const kin::PoseVector pose_error = e.pose.vector() - a.target.vector();
  const auto [pose_worst, axis] = checks::pose_ratio(pose_error, static_.pose);
  if (checks::leg_worst(leg_error) <= checks::static_leg_allowance(static_, config_.legs) && pose_worst <= 1.0) {
    for (int ax = 0; ax < 6; ++ax) a.final_error[ax] = std::abs(pose_error[ax]) / config_.axes[ax].resolution;
    ++counters_.completed;
    const double elapsed = e.legs.time - a.command_time;
    return finish(drive_.positions_known() ? DevState::ON : DevState::STANDBY,
                  fmt::format("{} in {} ({} corrections)", a.homing ? "homed: at the home pose" : "move complete",
                              clock_.duration_text(elapsed), a.corrections),
                  false);
  }
  if (a.corrections >= options_.max_correction_tries)
    return fail(
        fmt::format("not inside the static thresholds after {} corrections: leg error {:.3f} um, {}. A leg "
                    "does not follow its motor; check the legs, then Init and Home (the encoders may be "
                    "wrong, so the platform counts as not homed)",
                    a.corrections, checks::leg_worst(leg_error) * 1e3, checks::axis_error_text(axis, pose_error[axis])),
        true);
  if (e.legs.time - a.settle_start > options_.settle_timeout_s)
    return fail(
        fmt::format("not inside the static thresholds {:.1f} s after the plan ended", options_.settle_timeout_s));
  const LegVector command = backlash_.correction(target_legs, e.legs.encoder);
  const DriveResult r = drive_.move_legs(command, a.speed, a.acceleration);
  if (!r.ok()) return fail("a correction move was refused: " + r.message);
  backlash_.note_travel(command - e.legs.encoder);
  ++a.corrections;
  ++counters_.corrections;
  spdlog::debug("{}: correction {}: leg error {:.3f} um", options_.name, a.corrections,
                checks::leg_worst(leg_error) * 1e3);
  return {};
}

Result<std::string> MoveSupervisor::start_homing(const Estimate& now, const kin::Vec3& pivot, double speed,
                                                 double acceleration) {
  if (phase_ != Phase::idle) return Error{reason::kNotAllowed, fmt::format("busy ({})", to_string(phase_))};
  if (auto f = standing_fault(now)) return Error{reason::kNotAllowed, "cannot home: " + *f};
  active_ = std::make_unique<SupervisedMove>();
  active_->pivot = pivot;
  active_->speed = speed;
  active_->acceleration = acceleration;
  active_->target = kin::Pose{};
  active_->command_time = now.legs.time;
  active_->homing.emplace(config_, drive_, backlash_, pivot, speed, acceleration);
  phase_ = Phase::homing;
  ++counters_.homings;
  const DriveResult r = active_->homing->begin();
  if (!r.ok()) {
    abandon();
    return Error{reason::kDriveError, "homing could not start: " + r.message};
  }
  return std::string("homing: synchronized move down to the reverse limit switches");
}

SupervisorOutcome MoveSupervisor::step_homing(const Estimate& e) {
  SupervisedMove& a = *active_;
  // Not `plan_clock(e) < duration`: a plan clock the drive cannot tell yet ends nothing.
  const bool home_plan_ended = a.plan && !(plan_clock(e) < plan::duration(*a.plan));
  const HomingNext next = a.homing->advance(e, home_plan_ended);
  switch (next.kind) {
    case HomingNext::Kind::wait: return {};
    case HomingNext::Kind::fail: return fail(next.failure);
    case HomingNext::Kind::plan_home: {
      a.target = kin::Pose{};
      // The plan runs under the homing sequence (Phase::homing stays): run() leaves the phase.
      auto launched = launch(e, a.target);
      if (!launched) return fail("homing: the move home could not be planned: " + launched.error().desc);
      return {};
    }
    case HomingNext::Kind::settle:
      phase_ = Phase::settling;
      a.settle_start = e.legs.time;
      return {};
  }
  return {};
}

LegVector MoveSupervisor::leg_errors(const Estimate& e, const kin::Pose& set_pose, const kin::Vec3& pivot) const {
  // While a Stop brakes a plan the legs follow the plan's path down the braking: the
  // set point (the abandoned move's target) is millimetres away from them.
  if (const std::optional<double> t = running_plan_time(e))
    return e.legs.encoder - plan::reference_legs(*active_->plan, *t);
  return e.legs.encoder - kin::leg_deltas(config_.geometry, set_pose, pivot);
}

double MoveSupervisor::supervision_rate_hz() const {
  const double rate = config_.legs.max_speed / (kSupervisionStepOfThreshold * dynamic_.leg);
  return std::clamp(rate, 1.0, kMaxSupervisionRateHz);
}

}  // namespace hexapod::dev
