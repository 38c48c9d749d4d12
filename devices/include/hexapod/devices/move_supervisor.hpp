#pragma once
// The closed loop of the thesis' controller, with its faults removed: it starts a
// planned move on the drive, checks each state estimate against the plan (leg
// threshold t2, pose threshold t1; dynamic set during motion, static set at the
// end), stops all legs together and re-plans when a check fails, corrects until
// the platform is inside the static thresholds, watches the limit switches, and
// runs the homing sequence. It decides; the device applies its decisions to the
// state machine. All calls are made with the device's mutex held.
//
// Its rooms (docs/architecture.md, "The move supervisor's rooms"): starting and
// planning in move_supervisor_start.cpp, the closed loop, stop, finish and fail in
// move_supervisor.cpp, reports in move_supervisor_report.cpp; the checks
// (move_checks), the limit switches (limit_switches), homing (homing_sequence), the
// lash (backlash_tracker.hpp) and the drive's clock (drive_clock.hpp) in their own.
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/backlash_tracker.hpp"
#include "hexapod/devices/device.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/devices/drive_clock.hpp"
#include "hexapod/devices/estimator.hpp"
#include "hexapod/motion/planner.hpp"

namespace hexapod::motion {
struct MovePlan;
}

namespace hexapod::dev {

struct SupervisedMove;  // the active move (supervised_move.hpp)

// What the supervisor takes from its device's options.
struct SupervisorOptions {
  std::string name = "sim/hexapod/m3";  // the device's, for the log
  int max_correction_tries = 8;         // per move: static corrections, and stop-and-replan tries, before FAULT
  double settle_timeout_s = 10;         // s after the plan ends to be inside the static thresholds
};

struct SupervisorOutcome {
  std::optional<DevState> new_state;         // a transition, when set
  std::string status;                        // the status text that goes with it
  // After Stop, Abort, a limit or a fault: the set point must agree with where the
  // platform stopped (the device keeps the axes that still agree, replaces the rest).
  bool reconcile_set_point = false;
  bool persist = false;                      // properties changed (homed)
  bool hexapod_fault = false;                // with FAULT: a fault of the hexapod (needs Init), not of the link
  std::optional<std::string> progress;       // no transition: a new status text for the running motion
  static SupervisorOutcome transition(DevState state, std::string status) {
    SupervisorOutcome out;
    out.new_state = state;
    out.status = std::move(status);
    return out;
  }
};

struct MoveStart {
  std::string description;  // "moving to (x, y, z, theta, phi, psi) in 4.72 s"
  Json plan;                // duration_s, segments, limiting_leg, ...
  Json to_json() const {
    Json j = plan;
    j["message"] = description;
    return j;
  }
};

enum class Phase {
  idle,
  executing,   // the planned move runs
  recovering,  // a dynamic check failed: all legs stopping, then re-plan
  settling,    // the plan ended: correcting into the static thresholds
  stopping,    // Stop or Abort requested: waiting for the legs to stand still
  retargeting, // a new target: the legs brake along the present line, then re-plan from rest
  homing,      // the homing sequence has control (its steps: homing_sequence.hpp)
};
const char* to_string(Phase phase);

struct SupervisorCounters {
  long moves = 0;              // moves started
  long completed = 0;          // moves that ended inside the static thresholds
  long corrections = 0;        // static corrections (leg moves after a plan)
  long dynamic_recoveries = 0; // stop-and-replan after a dynamic threshold was exceeded
  long stops = 0;
  long aborts = 0;
  long limit_hits = 0;
  long faults = 0;
  long homings = 0;
  long retargets = 0;          // moves given a new target while they ran
};

class MoveSupervisor {
 public:
  // `config` and `drive` must outlive the supervisor.
  MoveSupervisor(const config::HexapodConfig& config, Drive& drive, SupervisorOptions options);
  ~MoveSupervisor();

  // Plans a straight-line move from the estimate to `target` and starts it.
  Result<MoveStart> start_move(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot, double speed,
                               double acceleration);
  // A path planned by the caller (a fly scan's line, a trajectory) run as a move, under
  // the same closed loop. `planner` gets the start the planner must use (the estimate,
  // clamped as start_move clamps it) and the backlash state, limits and motor steps;
  // it returns the plan or why there is none. A failed dynamic check stops the legs and
  // ends in ALARM instead of re-planning: a straight retry is not the path asked for.
  // `straight`: the plan is one straight line (checked for leaving it, as a move is).
  // `via_times`: plan times (s) at which the path passes points the caller asked for;
  // the move's report gives the deviation at each.
  using PathPlanner =
      std::function<Result<std::shared_ptr<const motion::MovePlan>>(const kin::Pose& from,
                                                                   const motion::PlanRequest& request)>;
  // The move's target is the plan's end.
  Result<MoveStart> start_path(const Estimate& now, const kin::Vec3& pivot, double speed, double acceleration,
                               const PathPlanner& planner, bool straight, std::vector<double> via_times = {});
  // A straight move in progress (start_move's: not a path, not a homing) given a new
  // target: checked whole first (the target's plan from the present pose, as start_move
  // plans it); then the legs brake along the present line, as Stop brakes them (a running
  // cam table cannot be changed in flight), and the move goes on from rest to `target`
  // under the same closed loop. Refused, the move runs on unchanged.
  Result<MoveStart> retarget(const Estimate& now, const kin::Pose& target);
  // Whether retarget() can take the active move: a straight move, not being stopped and
  // not recovering from a dynamic threshold (its retry checks the line first).
  bool retargetable() const;
  // Where the active move ends (about its pivot), when one is active.
  std::optional<kin::Pose> target() const;
  // What start_move and start_path plan with for a move from `now`: the same backlash
  // state, limits and motor steps (and the start, clamped onto an axis limit it overshot).
  motion::PlanRequest path_request(const Estimate& now, const kin::Vec3& pivot, double speed,
                                   double acceleration) const;
  kin::Pose path_start(const Estimate& now) const { return plan_start(now); }
  // Whether every leg's place in its lash is known (a direction or a band position):
  // until then (after start-up) a plan cannot take the lash up before it moves.
  bool backlash_known() const { return backlash_.known(); }
  // Plan time of the running plan at `e` (s), when a plan runs.
  std::optional<double> running_plan_time(const Estimate& e) const;
  // Counts the plans given to the drive (a retry's too): the running plan's number, or
  // the last one's; rows of a plan's time are told from another plan's by it.
  std::uint64_t plan_serial() const { return plans_executed_; }
  // The plan's reference pose and legs at `e` while a plan runs, else nothing.
  std::optional<kin::Pose> reference_pose(const Estimate& e) const;

  Result<std::string> start_homing(const Estimate& now, const kin::Vec3& pivot, double speed, double acceleration);

  void request_stop(bool abort);  // the drive was told already
  void abandon();                 // forget the active move (fault, re-init)
  // After a move abandoned mid-line (a lost link): how far `e`, the pose at rest, is
  // off that move's straight line, said once; nothing when no line was abandoned.
  std::optional<std::string> rest_off_abandoned_line(const Estimate& e);

  // One supervision step for a new estimate; `state` is the device's present state.
  SupervisorOutcome step(const Estimate& estimate, DevState state);

  Phase phase() const { return phase_; }
  // Encoder minus reference per leg (mm), against the reference the legs actually
  // follow: the plan's while it runs and while a Stop brakes it (the drive's plan clock
  // then follows the braking, PlanSequencer::plan_time), the inverse kinematics of the
  // set point at rest (after a Stop: where the platform came to rest).
  LegVector leg_errors(const Estimate& estimate, const kin::Pose& set_pose, const kin::Vec3& pivot) const;
  // The rate (Hz) at which the device reads the drive and supervises while anything
  // moves, whatever its estimate rate: fast enough that a leg at its speed limit travels
  // at most kSupervisionStepOfThreshold of the dynamic leg threshold between two checks,
  // so that a leg that stops following its motor is caught just past the threshold
  // (an estimate rate of 1 Hz let the platform tilt 10 times past it).
  double supervision_rate_hz() const;
  static constexpr double kSupervisionStepOfThreshold = 0.05;
  static constexpr double kMaxSupervisionRateHz = 10000;  // the estimate rate's own ceiling
  // A fault cause that is still present (a broken switch wire), or nothing.
  std::optional<std::string> standing_fault(const Estimate& estimate) const;

  Json diagnostics() const;
  Json move_json() const;
  Json thresholds_json() const;
  void restore_thresholds(const Json& thresholds);
  const SupervisorCounters& counters() const { return counters_; }
  const config::Thresholds& static_thresholds() const { return static_; }

  // Whether `target` can be planned from `now` exactly as start_move would plan it:
  // the planned duration (s), or every reason it cannot.
  Result<double> feasibility(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot, double speed,
                             double acceleration) const;
  // The plan start_move would start for `target` from `now`, described, without starting it.
  Result<MoveStart> preview(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot, double speed,
                            double acceleration) const;

 private:
  SupervisorOutcome step_at_rest(const Estimate& e, DevState state);
  SupervisorOutcome step_motion(const Estimate& e);
  SupervisorOutcome step_stopping();
  SupervisorOutcome step_executing(const Estimate& e);
  // Keeps the move's largest deviations, and each via point's as the plan passes it.
  void note_errors(const LegVector& leg_error, const kin::PoseVector& pose_error, double plan_time);
  // A dynamic check failed (`what`, the leg with the largest error, whether the
  // platform left its line): stop every leg, then fail, end or re-plan.
  SupervisorOutcome on_violation(const Estimate& e, const std::string& what, int worst_leg, bool off_line);
  SupervisorOutcome step_recovering(const Estimate& e);
  SupervisorOutcome step_retargeted(const Estimate& e);  // the legs stand after a retarget's braking
  SupervisorOutcome step_settling(const Estimate& e);
  // Time into the running plan (s): the drive's own account when it gives one.
  double plan_clock(const Estimate& e) const;
  SupervisorOutcome step_homing(const Estimate& e);
  // `encoders_doubtful`: a leg did not follow its motor, so its encoder may be what
  // failed: the platform is no longer homed (a stopped encoder would leave a wrong
  // pose that looks right).
  SupervisorOutcome fail(const std::string& why, bool encoders_doubtful = false);
  SupervisorOutcome finish(DevState state, const std::string& status, bool adopt);
  Result<MoveStart> launch(const Estimate& now, const kin::Pose& target);
  // The end of every start: a refused one leaves no move active, a begun one is counted.
  Result<MoveStart> counted(Result<MoveStart> started);
  // Starts `plan` on the drive (after the limit-switch checks) as the active move's plan.
  Result<MoveStart> run(const Estimate& now, std::shared_ptr<const motion::MovePlan> plan, const kin::Pose& from,
                        const kin::Pose& target);
  // The planner's input for a move from `now` (its start clamped onto an axis limit it
  // overshot within the static threshold), shared by launch() and feasibility().
  kin::Pose plan_start(const Estimate& now) const;
  // The largest |deviation| / dynamic threshold of the estimate from the move's
  // original straight line, and the axis where it is largest.
  std::pair<double, int> off_line(const Estimate& e) const;
  // The FAULT text for a leg that did not follow its motor and left the line.
  std::string leg_fault_text(const Estimate& e) const;

  const config::HexapodConfig& config_;
  Drive& drive_;
  const SupervisorOptions options_;
  Phase phase_ = Phase::idle;
  std::unique_ptr<SupervisedMove> active_;
  std::optional<std::pair<kin::Pose, kin::Pose>> abandoned_line_;  // from, to of a move abandoned mid-line
  BacklashTracker backlash_;
  config::Thresholds static_;
  config::Thresholds dynamic_;
  SupervisorCounters counters_;
  std::uint64_t plans_executed_ = 0;
  Json last_move_ = Json::object();
  DriveClock clock_;
};

}  // namespace hexapod::dev
