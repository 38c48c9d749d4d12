#include "hexapod/devices/move_supervisor.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <limits>

#include "hexapod/devices/hexapod_device.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "plan_adapter.hpp"

namespace hexapod::dev {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Homing speeds as fractions of the leg speed limit: fast towards the switch,
// slow onto the index so that the edge is caught within one servo sample.
constexpr double kHomingApproachFraction = 1.0;
constexpr double kHomingIndexSpeed = 0.1;  // mm/s
// Above the index, the legs gather at this z before the synchronized move home.
constexpr double kHomingGatherFractionOfZMin = 0.95;
// Where the legs gather, above the index marks, before the synchronized move home.
kin::Pose homing_gather_pose(const config::HexapodConfig& config) {
  kin::Pose gather;
  gather.z = config.workspace.axes[2].min * kHomingGatherFractionOfZMin;
  return gather;
}
// A leg resting this far inside its stroke with an active switch has a broken wire.
constexpr double kSwitchWireMargin = 0.5;  // mm

std::string pose_text(const kin::Pose& p) {
  const auto v = kin::pose_to_mm_deg(p);
  // Fixed decimals at the axes' resolutions (1 um, ~0.02 urad), so that -1e-20 reads 0.
  auto clean = [](double x, int decimals) { return std::abs(x) < 0.5 * std::pow(10.0, -decimals) ? 0.0 : x; };
  return fmt::format("({:.4f}, {:.4f}, {:.4f} mm, {:.6f}, {:.6f}, {:.6f} deg)", clean(v[0], 4), clean(v[1], 4),
                     clean(v[2], 4), clean(v[3], 6), clean(v[4], 6), clean(v[5], 6));
}

double leg_worst(const LegVector& v) { return v.cwiseAbs().maxCoeff(); }

// The largest |error| / threshold over the six axes, and which axis it is.
std::pair<double, int> pose_ratio(const kin::PoseVector& error, const kin::PoseVector& threshold) {
  double worst = 0;
  int axis = 0;
  for (int a = 0; a < 6; ++a) {
    const double r = std::abs(error[a]) / threshold[a];
    if (r > worst) {
      worst = r;
      axis = a;
    }
  }
  return {worst, axis};
}

std::string axis_error_text(int axis, double error) {
  return kin::is_angular(axis) ? fmt::format("{} error {:.3g} urad", kin::kAxisNames[axis], error * 1e6)
                               : fmt::format("{} error {:.3g} um", kin::kAxisNames[axis], error * 1e3);
}
}  // namespace

// A transition of the device's state, with its status text.
SupervisorOutcome transition(DevState state, std::string status) {
  SupervisorOutcome out;
  out.new_state = state;
  out.status = std::move(status);
  return out;
}

const char* to_string(Phase p) {
  switch (p) {
    case Phase::idle: return "idle";
    case Phase::executing: return "executing";
    case Phase::recovering: return "recovering";
    case Phase::settling: return "settling";
    case Phase::stopping: return "stopping";
    case Phase::homing: return "homing";
  }
  return "idle";
}

const char* to_string(HomingStep s) {
  switch (s) {
    case HomingStep::none: return "none";
    case HomingStep::move_down: return "move_down";
    case HomingStep::to_reverse: return "to_reverse_limit";
    case HomingStep::find_index: return "find_index";
    case HomingStep::index_to_home: return "index_to_home";
    case HomingStep::move_home: return "move_home";
  }
  return "none";
}

struct MoveSupervisor::Active {
  plan::PlanPtr plan;
  kin::Pose target;
  kin::Vec3 pivot = kin::Vec3::Zero();
  double speed = 0;
  double acceleration = 0;
  double command_time = kNaN;  // drive time when the move was commanded
  double start_time = kNaN;    // drive time when the present plan started
  double settle_start = kNaN;
  int corrections = 0;
  int recoveries = 0;
  bool stop_is_abort = false;
  // The straight line the user asked for: every retry must start on it (within the
  // dynamic thresholds), or the platform is not where any plan expects it.
  kin::Pose line_from;
  bool line_known = false;
  std::string violation;   // the dynamic check that failed last, for the fault text
  int violating_leg = -1;  // 0-based, the leg with the largest error then
  double last_progress = -std::numeric_limits<double>::infinity();  // drive time (s)
  std::array<bool, 6> switch_active_at_start{};
  // Largest deviations from the reference during the move, in units of the axis
  // resolution (as the thesis' table 4.1), and of the legs in mm.
  std::array<double, 6> max_dynamic_error{};
  double max_leg_error = 0;
  std::array<double, 6> final_error{};
  // A path planned by the caller (start_path): no re-planning; a curve is not checked
  // against a straight line.
  bool prepared = false;
  bool prepared_curve = false;
  std::vector<double> via_times;                    // s, plan time of each via point
  std::vector<std::array<double, 6>> via_errors;    // |estimate - reference| there, in axis resolutions
  std::size_t vias_passed = 0;
  // Homing
  bool homing = false;
  double homing_step_start = kNaN;
  HomingStep reported_step = HomingStep::none;  // the step the status text last named
  LegVector step_start_legs = LegVector::Zero();  // mm, encoders when the present step began
};

MoveSupervisor::MoveSupervisor(const config::HexapodConfig& config, Drive& drive, const HexapodDeviceOptions& options)
    : config_(config), drive_(drive), options_(options), static_(config.static_thresholds),
      dynamic_(config.dynamic_thresholds) {}

MoveSupervisor::~MoveSupervisor() = default;

Json MoveSupervisor::thresholds_json() const {
  auto one = [](const config::Thresholds& t) {
    Json pose = Json::array();
    for (int a = 0; a < 6; ++a) pose.push_back(t.pose[a] * (a >= 3 ? 1e6 : 1e3));
    return Json{{"pose_um_urad", pose}, {"leg_um", t.leg * 1e3}};
  };
  return Json{{"static", one(static_)}, {"dynamic", one(dynamic_)}};
}

void MoveSupervisor::restore_thresholds(const Json& j) {
  auto one = [](const Json& s, config::Thresholds& t) {
    const auto pose = s.at("pose_um_urad").get<std::array<double, 6>>();
    const double leg = s.at("leg_um").get<double>();
    config::Thresholds parsed;
    for (int a = 0; a < 6; ++a) {
      if (!(pose[a] > 0)) throw std::runtime_error("thresholds must be > 0");
      parsed.pose[a] = pose[a] * (a >= 3 ? 1e-6 : 1e-3);
    }
    if (!(leg > 0)) throw std::runtime_error("thresholds must be > 0");
    parsed.leg = leg * 1e-3;
    t = parsed;
  };
  one(j.at("static"), static_);
  one(j.at("dynamic"), dynamic_);
}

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

Result<double> MoveSupervisor::feasibility(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot,
                                           double speed, double acceleration) const {
  auto p = plan::make(config_, {.from = plan_start(now), .to = target, .pivot = pivot, .speed = speed,
                                .acceleration = acceleration, .last_direction = last_direction_, .band = band_,
                                .motor_steps = now.legs.motor_steps});
  if (!p) return p.error();
  return plan::duration(*p.value());
}

namespace {
// The largest |deviation| / threshold of `pose` from the segment from -> to, and the
// axis where it is largest: the nearest point of the segment, with each axis scaled by
// its threshold so that mm and rad weigh alike.
std::pair<double, int> off_segment(const kin::Pose& from_pose, const kin::Pose& to, const kin::Pose& pose,
                                   const kin::PoseVector& threshold) {
  const kin::PoseVector from = from_pose.vector();
  const kin::PoseVector span = to.vector() - from;
  const kin::PoseVector scaled_span = span.cwiseQuotient(threshold);
  const kin::PoseVector scaled_offset = (pose.vector() - from).cwiseQuotient(threshold);
  const double length2 = scaled_span.squaredNorm();
  const double s = length2 > 0 ? std::clamp(scaled_offset.dot(scaled_span) / length2, 0.0, 1.0) : 0.0;
  return pose_ratio(pose.vector() - (from + s * span), threshold);
}

// "psi 12.7 urad" / "z 3.1 um": an axis' deviation in the units a person reads.
std::string deviation_text(int axis, double value) {
  return kin::is_angular(axis) ? fmt::format("{} {:.1f} urad", kin::kAxisNames[axis], value * 1e6)
                               : fmt::format("{} {:.1f} um", kin::kAxisNames[axis], value * 1e3);
}
}  // namespace

std::pair<double, int> MoveSupervisor::off_line(const Estimate& e) const {
  const Active& a = *active_;
  if (!a.line_known) return {0.0, 0};
  return off_segment(a.line_from, a.target, e.pose, dynamic_.pose);
}

std::optional<std::string> MoveSupervisor::rest_off_abandoned_line(const Estimate& e) {
  if (!abandoned_line_) return std::nullopt;
  const auto [worst, axis] = off_segment(abandoned_line_->first, abandoned_line_->second, e.pose, dynamic_.pose);
  abandoned_line_.reset();
  return fmt::format("came to rest {} off the straight line of the move ({} the dynamic threshold {})",
                     deviation_text(axis, worst * dynamic_.pose[axis]), worst <= 1.0 ? "within" : "BEYOND",
                     deviation_text(axis, dynamic_.pose[axis]));
}

std::string MoveSupervisor::leg_fault_text(const Estimate& e) const {
  const Active& a = *active_;
  const auto [worst, axis] = off_line(e);
  const kin::PoseVector threshold = dynamic_.pose;
  const double off = worst * threshold[axis];
  const std::string off_text = kin::is_angular(axis) ? fmt::format("{:.1f} urad", off * 1e6)
                                                     : fmt::format("{:.1f} um", off * 1e3);
  const std::string limit_text = kin::is_angular(axis) ? fmt::format("{:.1f} urad", threshold[axis] * 1e6)
                                                       : fmt::format("{:.1f} um", threshold[axis] * 1e3);
  return fmt::format("leg {} does not follow its motor ({}): all legs stopped at once, {} {} off the straight line "
                     "(dynamic threshold {}), so no retry. Check leg {} (stall, missed steps, encoder), then Init "
                     "and Home (the encoders may be wrong, so the platform counts as not homed)",
                     a.violating_leg + 1, a.violation, kin::kAxisNames[axis], off_text, limit_text,
                     a.violating_leg + 1);
}

Result<MoveStart> MoveSupervisor::launch(const Estimate& now, const kin::Pose& target) {
  Active& a = *active_;
  const kin::Pose from = plan_start(now);
  auto p = plan::make(config_, {.from = from, .to = target, .pivot = a.pivot, .speed = a.speed,
                                .acceleration = a.acceleration, .last_direction = last_direction_, .band = band_,
                                .motor_steps = now.legs.motor_steps});
  if (!p) return p.error();
  return run(now, p.value(), from, target);
}

Result<MoveStart> MoveSupervisor::run(const Estimate& now, plan::PlanPtr plan, const kin::Pose& from,
                                      const kin::Pose& target) {
  Active& a = *active_;
  if (!a.line_known && !a.homing && !a.prepared_curve) {
    a.line_from = from;
    a.line_known = true;
  }
  // Moving away from an active limit switch is allowed; further into it is not.
  const auto dirs = plan::directions(*plan);
  for (int i = 0; i < 6; ++i) {
    if (now.legs.reverse_limit[i] && dirs[i] < 0)
      return Error{reason::kOutOfRange, fmt::format("leg {} is on its reverse limit switch: this move would drive it "
                                                    "further down; only moves that lengthen leg {} are allowed",
                                                    i + 1, i + 1)};
    if (now.legs.forward_limit[i] && dirs[i] > 0)
      return Error{reason::kOutOfRange, fmt::format("leg {} is on its forward limit switch: this move would drive it "
                                                    "further up; only moves that shorten leg {} are allowed",
                                                    i + 1, i + 1)};
  }
  const DriveResult r = drive_.execute(*plan);
  if (!r.ok()) return Error{reason::kDriveError, std::string("the drive refused the move: ") + r.message};
  LegReadings after;
  a.start_time = drive_.read(after).ok() ? after.time : now.legs.time;
  if (std::isnan(a.command_time)) a.command_time = a.start_time;
  a.plan = std::move(plan);
  ++plans_executed_;
  for (int i = 0; i < 6; ++i) {
    a.switch_active_at_start[i] = now.legs.reverse_limit[i] || now.legs.forward_limit[i];
  }
  note_plan(*a.plan);
  phase_ = Phase::executing;
  MoveStart start;
  start.plan = plan::to_json(*a.plan);
  start.description = fmt::format("moving to {} in {}", pose_text(target), duration_text(plan::duration(*a.plan)));
  return start;
}

Result<MoveStart> MoveSupervisor::start_move(const Estimate& now, const kin::Pose& target, const kin::Vec3& pivot,
                                             double speed, double acceleration) {
  if (phase_ != Phase::idle) return Error{reason::kNotAllowed, fmt::format("busy ({})", to_string(phase_))};
  active_ = std::make_unique<Active>();
  active_->target = target;
  active_->pivot = pivot;
  active_->speed = speed;
  active_->acceleration = acceleration;
  return counted(launch(now, target));
}

motion::PlanRequest MoveSupervisor::path_request(const Estimate& now, const kin::Vec3& pivot, double speed,
                                                 double acceleration) const {
  return plan::to_request({.from = plan_start(now), .to = plan_start(now), .pivot = pivot, .speed = speed,
                           .acceleration = acceleration, .last_direction = last_direction_, .band = band_,
                           .motor_steps = now.legs.motor_steps});
}

Result<MoveStart> MoveSupervisor::start_path(const Estimate& now, const kin::Vec3& pivot, double speed,
                                             double acceleration, const PathPlanner& planner, bool straight,
                                             std::vector<double> via_times) {
  if (phase_ != Phase::idle) return Error{reason::kNotAllowed, fmt::format("busy ({})", to_string(phase_))};
  const kin::Pose from = plan_start(now);
  auto planned = planner(from, path_request(now, pivot, speed, acceleration));
  if (!planned) return planned.error();
  active_ = std::make_unique<Active>();
  Active& a = *active_;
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
  if (!active_ || !active_->plan || (phase_ != Phase::executing && phase_ != Phase::stopping)) return std::nullopt;
  return plan_clock(e);
}

std::optional<kin::Pose> MoveSupervisor::reference_pose(const Estimate& e) const {
  const std::optional<double> t = running_plan_time(e);
  if (!t) return std::nullopt;
  return plan::reference_pose(*active_->plan, *t);
}

void MoveSupervisor::request_stop(bool abort) {
  if (phase_ == Phase::idle) return;
  ++(abort ? counters_.aborts : counters_.stops);
  if (active_) active_->stop_is_abort = abort;
  phase_ = Phase::stopping;
  homing_step_ = HomingStep::none;
}

void MoveSupervisor::abandon() {
  // Where the platform comes to rest is judged against this line once it stands.
  if (active_ && active_->line_known && phase_ != Phase::idle)
    abandoned_line_ = std::make_pair(active_->line_from, active_->target);
  phase_ = Phase::idle;
  homing_step_ = HomingStep::none;
  active_.reset();
}

SupervisorOutcome MoveSupervisor::fail(const std::string& why, bool encoders_doubtful) {
  drive_.abort();
  if (encoders_doubtful) (void)drive_.set_positions_known(false);
  ++counters_.faults;
  spdlog::error("{}: FAULT: {}", options_.name, why);
  last_move_["result"] = "fault: " + why;
  phase_ = Phase::idle;
  homing_step_ = HomingStep::none;
  active_.reset();
  SupervisorOutcome out = transition(DevState::FAULT, why);
  out.reconcile_set_point = true;
  out.hexapod_fault = true;
  return out;
}

SupervisorOutcome MoveSupervisor::finish(DevState state, const std::string& status, bool adopt) {
  phase_ = Phase::idle;
  homing_step_ = HomingStep::none;
  last_move_ = move_json();
  last_move_["result"] = status;
  active_.reset();
  SupervisorOutcome out = transition(state, status);
  out.reconcile_set_point = adopt;
  out.persist = true;
  return out;
}

std::optional<std::string> MoveSupervisor::standing_fault(const Estimate& e) const {
  for (int i = 0; i < 6; ++i) {
    if (e.legs.reverse_limit[i] && e.legs.forward_limit[i])
      return fmt::format("leg {}: both limit switches read active at once: a broken wire or connector (switches are "
                         "normally closed). Check the cabling of leg {}",
                         i + 1, i + 1);
    if (!drive_.positions_known() || e.legs.any_moving()) continue;
    const double pos = e.legs.encoder[i];
    if (e.legs.reverse_limit[i] && pos > config_.legs.reverse_limit_switch[i] + kSwitchWireMargin)
      return fmt::format("leg {}: reverse limit switch reads active at {:.4f} mm, {:.3f} mm away from the switch: "
                         "broken wire (normally closed). Check the cabling of leg {}",
                         i + 1, pos, pos - config_.legs.reverse_limit_switch[i], i + 1);
    if (e.legs.forward_limit[i] && pos < config_.legs.forward_limit_switch[i] - kSwitchWireMargin)
      return fmt::format("leg {}: forward limit switch reads active at {:.4f} mm, {:.3f} mm away from the switch: "
                         "broken wire (normally closed). Check the cabling of leg {}",
                         i + 1, pos, config_.legs.forward_limit_switch[i] - pos, i + 1);
  }
  return std::nullopt;
}

std::optional<std::string> MoveSupervisor::limit_problem(const Estimate& e) const {
  const auto dirs = active_ && active_->plan ? plan::directions(*active_->plan) : std::array<int, 6>{};
  for (int i = 0; i < 6; ++i) {
    const bool at_start = active_ && active_->switch_active_at_start[i];
    if (e.legs.reverse_limit[i] && (!at_start || dirs[i] < 0))
      return fmt::format("leg {} reverse limit switch hit: all legs stopped; moves that lengthen leg {} are allowed",
                         i + 1, i + 1);
    if (e.legs.forward_limit[i] && (!at_start || dirs[i] > 0))
      return fmt::format("leg {} forward limit switch hit: all legs stopped; moves that shorten leg {} are allowed",
                         i + 1, i + 1);
  }
  return std::nullopt;
}

void MoveSupervisor::note_clock(const Estimate& e) {
  constexpr double kSamplePeriod = 0.2;  // s of wall-clock time between samples of the rate
  if (clock_wall_ == 0 || e.wall_time < clock_wall_ || e.legs.time < clock_drive_) {
    clock_wall_ = e.wall_time;
    clock_drive_ = e.legs.time;
    return;
  }
  if (e.wall_time - clock_wall_ < kSamplePeriod) return;
  const double rate = (e.legs.time - clock_drive_) / (e.wall_time - clock_wall_);
  clock_rate_ = std::isnan(clock_rate_) ? rate : 0.7 * clock_rate_ + 0.3 * rate;
  clock_wall_ = e.wall_time;
  clock_drive_ = e.legs.time;
}

std::string MoveSupervisor::duration_text(double drive_seconds) const {
  // Within 10 % of wall-clock speed (a loaded host, a late sample) it is wall-clock.
  if (std::isnan(clock_rate_) || clock_rate_ <= 0 || std::abs(clock_rate_ - 1.0) < 0.1)
    return fmt::format("{:.3f} s", drive_seconds);
  return fmt::format("{:.3f} s of controller time ({:.3f} s wall-clock at x{:.3g})", drive_seconds,
                     drive_seconds / clock_rate_, clock_rate_);
}

SupervisorOutcome MoveSupervisor::step(const Estimate& e, DevState state) {
  note_clock(e);
  if (phase_ != Phase::idle) {
    SupervisorOutcome out = phase_ == Phase::homing ? step_homing(e) : step_motion(e);
    if (!out.new_state && active_ && active_->homing) out.progress = throttled_progress(e);
    return out;
  }
  // At rest: a switch that cannot be active is a fault; an active one is an alarm.
  if (state == DevState::FAULT || state == DevState::OFF || state == DevState::INIT) return {};
  if (auto f = standing_fault(e)) {
    ++counters_.faults;
    SupervisorOutcome out = transition(DevState::FAULT, *f);
    out.hexapod_fault = true;
    return out;
  }
  bool any_switch = false;
  for (int i = 0; i < 6; ++i) any_switch = any_switch || e.legs.reverse_limit[i] || e.legs.forward_limit[i];
  if (any_switch && state != DevState::ALARM) {
    for (int i = 0; i < 6; ++i) {
      if (e.legs.reverse_limit[i] || e.legs.forward_limit[i])
        return transition(DevState::ALARM, fmt::format("leg {} is on its {} limit switch: move away from it", i + 1,
                                                       e.legs.reverse_limit[i] ? "reverse" : "forward"));
    }
  }
  if (!any_switch && state == DevState::ALARM) {
    return transition(drive_.positions_known() ? DevState::ON : DevState::STANDBY, "limit switches clear: ready");
  }
  return {};
}

double MoveSupervisor::plan_clock(const Estimate& e) const {
  return e.legs.plan_time ? *e.legs.plan_time : e.legs.time - active_->start_time;
}

SupervisorOutcome MoveSupervisor::step_motion(const Estimate& e) {
  Active& a = *active_;
  if (phase_ == Phase::stopping) {
    if (e.legs.any_moving()) return {};
    const bool abort = a.stop_is_abort;
    return finish(drive_.positions_known() ? DevState::ON : DevState::STANDBY,
                  abort ? "aborted: all legs stopped at once" : "stopped: all legs decelerated together", true);
  }
  if (phase_ != Phase::recovering) {
    if (auto problem = limit_problem(e)) {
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
  const double t = plan_clock(e);
  switch (phase_) {
    case Phase::executing: {
      const LegVector leg_error = e.legs.encoder - plan::reference_legs(*a.plan, t);
      const kin::PoseVector pose_error = e.pose.vector() - plan::reference_pose(*a.plan, t).vector();
      for (int ax = 0; ax < 6; ++ax)
        a.max_dynamic_error[ax] = std::max(a.max_dynamic_error[ax], std::abs(pose_error[ax]) / config_.axes[ax].resolution);
      a.max_leg_error = std::max(a.max_leg_error, leg_worst(leg_error));
      // The deviation where the path passes a point the caller asked for: at the first
      // estimate at or after its time.
      while (a.vias_passed < a.via_times.size() && t >= a.via_times[a.vias_passed]) {
        for (int ax = 0; ax < 6; ++ax)
          a.via_errors[a.vias_passed][ax] = std::abs(pose_error[ax]) / config_.axes[ax].resolution;
        ++a.vias_passed;
      }
      const auto [pose_worst, axis] = pose_ratio(pose_error, dynamic_.pose);
      const auto [line_worst, line_axis] = off_line(e);
      int worst_leg = 0;
      leg_error.cwiseAbs().maxCoeff(&worst_leg);
      const bool leg_bad = std::abs(leg_error[worst_leg]) > dynamic_.leg;
      if (leg_bad || pose_worst > 1.0 || line_worst > 1.0) {
        a.violation =
            leg_bad ? fmt::format("leg {} error {:.2f} um is beyond the dynamic threshold {:.2f} um", worst_leg + 1,
                                  leg_error[worst_leg] * 1e3, dynamic_.leg * 1e3)
            : pose_worst > 1.0
                ? fmt::format("{} is beyond the dynamic threshold", axis_error_text(axis, pose_error[axis]))
                : fmt::format("the platform is off the straight line beyond the dynamic threshold in {}",
                              kin::kAxisNames[line_axis]);
        a.violating_leg = worst_leg;
        if (a.prepared) {
          // A retry would be a straight move, not the path asked for: stop here.
          drive_.abort();
          if (line_worst > 1.0) return fail(leg_fault_text(e), true);
          return finish(DevState::ALARM,
                        fmt::format("{}: all legs stopped at once; a planned path is not retried. The platform is "
                                    "where it stopped; move it from there",
                                    a.violation),
                        true);
        }
        ++a.recoveries;
        ++counters_.dynamic_recoveries;
        // Every leg stops at once: a leg that does not follow its motor tilts the
        // platform for as long as the others travel on (a decelerated stop would let them).
        drive_.abort();
        if (line_worst > 1.0) return fail(leg_fault_text(e), true);
        if (a.recoveries > options_.max_correction_tries)
          return fail(fmt::format("{} again after {} stop-and-replan tries: leg {} does not follow its motor "
                                  "(stalled leg, missed steps or encoder fault). Check leg {}, then Init and Home "
                                  "(the encoders may be wrong, so the platform counts as not homed)",
                                  a.violation, a.recoveries - 1, worst_leg + 1, worst_leg + 1),
                      true);
        spdlog::warn("{}: {}: all legs stopped at once to re-plan (try {})", options_.name, a.violation,
                     a.recoveries);
        phase_ = Phase::recovering;
        return {};
      }
      if (t >= plan::duration(*a.plan) && !e.legs.any_moving()) {
        phase_ = Phase::settling;
        a.settle_start = e.legs.time;
      }
      return {};
    }
    case Phase::recovering: {
      if (e.legs.any_moving()) return {};
      // A retry starts only from where the line passes: from anywhere else its own
      // straight line would not be the one the user asked for.
      if (off_line(e).first > 1.0) return fail(leg_fault_text(e), true);
      auto relaunched = launch(e, a.target);
      if (!relaunched) return fail("re-planning after a stop failed: " + relaunched.error().desc);
      return {};
    }
    case Phase::settling: {
      if (e.legs.any_moving()) return {};
      const LegVector target_legs = kin::leg_deltas(config_.geometry, a.target, a.pivot);
      const LegVector leg_error = e.legs.encoder - target_legs;
      const kin::PoseVector pose_error = e.pose.vector() - a.target.vector();
      const auto [pose_worst, axis] = pose_ratio(pose_error, static_.pose);
      // One encoder count of quantisation is allowed on top of t2 (t2 is one count on the M3).
      const double leg_allowance = static_.leg + 0.5 / config_.legs.encoder_counts_per_mm;
      if (leg_worst(leg_error) <= leg_allowance && pose_worst <= 1.0) {
        for (int ax = 0; ax < 6; ++ax) a.final_error[ax] = std::abs(pose_error[ax]) / config_.axes[ax].resolution;
        ++counters_.completed;
        const double elapsed = e.legs.time - a.command_time;
        return finish(drive_.positions_known() ? DevState::ON : DevState::STANDBY,
                      fmt::format("{} in {} ({} corrections)", a.homing ? "homed: at the home pose" : "move complete",
                                  duration_text(elapsed), a.corrections),
                      false);
      }
      if (a.corrections >= options_.max_correction_tries)
        return fail(fmt::format("not inside the static thresholds after {} corrections: leg error {:.3f} um, {}. "
                                "A leg does not follow its motor; check the legs, then Init and Home (the encoders "
                                "may be wrong, so the platform counts as not homed)",
                                a.corrections, leg_worst(leg_error) * 1e3, axis_error_text(axis, pose_error[axis])),
                    true);
      if (e.legs.time - a.settle_start > options_.settle_timeout_s)
        return fail(fmt::format("not inside the static thresholds {:.1f} s after the plan ended", options_.settle_timeout_s));
      // A correction that turns a leg round first crosses what is left of its lash,
      // or the nut would not move at all.
      LegVector command = target_legs;
      for (int i = 0; i < 6; ++i) {
        const double d = target_legs[i] - e.legs.encoder[i];
        if (std::abs(d) < 0.5 / config_.legs.encoder_counts_per_mm) continue;
        const double lash = config_.legs.backlash[i];
        // Where the motor sits in its lash is not known yet (a move shorter than the
        // lash since start-up): crossing all of it makes sure that the nut moves. It
        // may overshoot by up to the lash, which the next correction, with the lash
        // then known, takes back; without it the motor would only wander in the lash.
        if (std::isnan(band_[i])) command[i] += d > 0 ? lash : -lash;
        else command[i] += d > 0 ? lash - band_[i] : -band_[i];
      }
      const DriveResult r = drive_.move_legs(command, a.speed, a.acceleration);
      if (!r.ok()) return fail("a correction move was refused: " + r.message);
      note_directions(command - e.legs.encoder);
      ++a.corrections;
      ++counters_.corrections;
      spdlog::debug("{}: correction {}: leg error {:.3f} um", options_.name, a.corrections, leg_worst(leg_error) * 1e3);
      return {};
    }
    default:
      return {};
  }
}

Result<std::string> MoveSupervisor::start_homing(const Estimate& now, const kin::Vec3& pivot, double speed,
                                                 double acceleration) {
  if (phase_ != Phase::idle) return Error{reason::kNotAllowed, fmt::format("busy ({})", to_string(phase_))};
  if (auto f = standing_fault(now)) return Error{reason::kNotAllowed, "cannot home: " + *f};
  for (int i = 0; i < 6; ++i) {
    if (now.legs.forward_limit[i] && now.legs.reverse_limit[i])
      return Error{reason::kNotAllowed, fmt::format("cannot home: leg {} reads both switches active", i + 1)};
  }
  active_ = std::make_unique<Active>();
  active_->homing = true;
  active_->pivot = pivot;
  active_->speed = speed;
  active_->acceleration = acceleration;
  active_->target = kin::Pose{};
  active_->command_time = now.legs.time;
  phase_ = Phase::homing;
  homing_step_ = HomingStep::move_down;
  ++counters_.homings;
  drive_.set_positions_known(false);
  // Steps 1 and 2 as one motion: every leg shortens at the same speed, so the
  // platform goes down without tilting until the first leg reaches its switch;
  // the controller stops each leg at its own reverse limit.
  LegVector speeds = LegVector::Constant(-speed * kHomingApproachFraction);
  note_directions(speeds);
  const DriveResult r = drive_.jog(speeds);
  if (!r.ok()) {
    abandon();
    return Error{reason::kDriveError, "homing could not start: " + r.message};
  }
  active_->homing_step_start = now.legs.time;
  return std::string("homing: synchronized move down to the reverse limit switches");
}

SupervisorOutcome MoveSupervisor::step_homing(const Estimate& e) {
  Active& a = *active_;
  auto all_at_reverse = [&] {
    for (int i = 0; i < 6; ++i)
      if (!e.legs.reverse_limit[i] || e.legs.moving[i]) return false;
    return true;
  };
  for (int i = 0; i < 6; ++i) {
    if (e.legs.forward_limit[i]) return fail(fmt::format("homing: leg {} forward limit switch active while moving "
                                                         "down: broken wire or reversed motor. Check leg {}", i + 1, i + 1));
  }
  switch (homing_step_) {
    case HomingStep::move_down: {
      bool any_at_limit = false;
      for (int i = 0; i < 6; ++i) any_at_limit = any_at_limit || e.legs.reverse_limit[i];
      if (any_at_limit) homing_step_ = HomingStep::to_reverse;
      [[fallthrough]];
    }
    case HomingStep::to_reverse: {
      if (e.legs.any_moving()) {
        // A leg that stopped without reaching its switch did not travel: stalled.
        for (int i = 0; i < 6; ++i)
          if (!e.legs.moving[i] && !e.legs.reverse_limit[i] && homing_step_ == HomingStep::to_reverse &&
              e.legs.stop_code[i] != StopCode::running && e.legs.stop_code[i] != StopCode::reverse_limit)
            return fail(fmt::format("homing: leg {} stopped before its reverse limit switch", i + 1));
        return {};
      }
      if (!all_at_reverse()) {
        for (int i = 0; i < 6; ++i)
          if (!e.legs.reverse_limit[i])
            return fail(fmt::format("homing: leg {} stopped without reaching its reverse limit switch (stop code "
                                    "{}): stalled leg or broken switch. Check leg {}, then Init",
                                    i + 1, static_cast<int>(e.legs.stop_code[i]), i + 1));
      }
      homing_step_ = HomingStep::find_index;
      std::array<bool, 6> all{};
      all.fill(true);
      const DriveResult r = drive_.find_index(all, kHomingIndexSpeed);
      if (!r.ok()) return fail("homing: find index refused: " + r.message);
      note_directions(LegVector::Constant(kHomingIndexSpeed));
      return {};
    }
    case HomingStep::find_index: {
      if (e.legs.any_moving()) return {};
      for (int i = 0; i < 6; ++i)
        if (e.legs.stop_code[i] != StopCode::find_edge_done && e.legs.stop_code[i] != StopCode::homing_done)
          return fail(fmt::format("homing: leg {} did not find its index mark (stop code {}): check its encoder",
                                  i + 1, static_cast<int>(e.legs.stop_code[i])));
      // The index marks are calibrated positions: from here the legs are known. The
      // controller zeroed each encoder at its index (FI), so a leg now reads its
      // distance from the mark (the return may end a backlash short of it).
      DriveResult r = drive_.define_position(config_.legs.index_position + e.legs.encoder);
      if (r.ok()) r = drive_.set_positions_known(true);
      if (!r.ok()) return fail("homing: defining the index positions failed: " + r.message);
      homing_step_ = HomingStep::index_to_home;
      const LegVector gather_legs = kin::leg_deltas(config_.geometry, homing_gather_pose(config_), a.pivot);
      r = drive_.move_legs(gather_legs, a.speed, a.acceleration);
      if (!r.ok()) return fail("homing: index-to-home move refused: " + r.message);
      note_directions(gather_legs - config_.legs.index_position);
      return {};
    }
    case HomingStep::index_to_home: {
      if (e.legs.any_moving()) return {};
      if (!e.valid()) return fail("homing: forward kinematics failed after the index-to-home move");
      homing_step_ = HomingStep::move_home;
      phase_ = Phase::homing;
      a.target = kin::Pose{};
      auto launched = launch(e, a.target);
      if (!launched) return fail("homing: the move home could not be planned: " + launched.error().desc);
      phase_ = Phase::homing;  // launch() sets executing; the homing sequence keeps control
      return {};
    }
    case HomingStep::move_home: {
      if (plan_clock(e) < plan::duration(*a.plan) || e.legs.any_moving()) return {};
      // Hand over to the ordinary settling so that home ends inside the static thresholds.
      phase_ = Phase::settling;
      homing_step_ = HomingStep::none;
      a.settle_start = e.legs.time;
      return {};
    }
    case HomingStep::none:
      break;
  }
  return {};
}

std::string MoveSupervisor::homing_progress(const Estimate& e) const {
  const Active& a = *active_;
  const auto& legs = config_.legs;
  const LegVector travelled = (e.legs.encoder - a.step_start_legs).cwiseAbs();
  // Upper bounds of what each later step takes: its longest leg travel at its speed.
  const LegVector switch_to_index = legs.index_position - legs.reverse_limit_switch;
  const kin::Pose gather = homing_gather_pose(config_);
  const LegVector gather_legs = kin::leg_deltas(config_.geometry, gather, a.pivot);
  const double index_s = switch_to_index.cwiseAbs().maxCoeff() / kHomingIndexSpeed;
  const double gather_s = (gather_legs - legs.index_position).cwiseAbs().maxCoeff() / a.speed;
  const double home_s = (kin::leg_deltas(config_.geometry, kin::Pose{}, a.pivot) - gather_legs).cwiseAbs().maxCoeff() / a.speed;
  auto legs_where = [&](auto&& done) {
    std::string list;
    int n = 0;
    for (int i = 0; i < 6; ++i)
      if (done(i)) {
        list += (list.empty() ? "" : " ") + std::to_string(i + 1);
        ++n;
      }
    return fmt::format("{} of 6{}", n, n ? " (legs " + list + ")" : "");
  };
  switch (homing_step_) {
    case HomingStep::move_down:
    case HomingStep::to_reverse: {
      const LegVector span = legs.forward_limit_switch - legs.reverse_limit_switch;
      const double down_s = (span - travelled).cwiseMax(0.0).maxCoeff() / a.speed;
      const auto at_switch = legs_where([&](int i) { return e.legs.reverse_limit[i] && !e.legs.moving[i]; });
      return fmt::format("homing 1/4: legs down to their reverse limit switches: {} there, {:.3f} mm travelled; at "
                         "most {:.0f} s left",
                         at_switch, travelled.maxCoeff(), down_s + index_s + gather_s + home_s);
    }
    case HomingStep::find_index: {
      const LegVector left = (switch_to_index.cwiseAbs() - travelled).cwiseMax(0.0);
      const auto found = legs_where([&](int i) { return !e.legs.moving[i]; });
      return fmt::format("homing 2/4: legs up to their encoder index marks at {} mm/s: {} found; at most {:.0f} s left",
                         kHomingIndexSpeed, found, left.maxCoeff() / kHomingIndexSpeed + gather_s + home_s);
    }
    case HomingStep::index_to_home: {
      const LegVector left = ((gather_legs - legs.index_position).cwiseAbs() - travelled).cwiseMax(0.0);
      const auto there = legs_where([&](int i) { return !e.legs.moving[i]; });
      return fmt::format("homing 3/4: legs from the index marks to z = {:.1f} mm: {} there; about {:.0f} s left",
                         gather.z, there, left.maxCoeff() / a.speed + home_s);
    }
    case HomingStep::move_home: {
      const double total = a.plan ? plan::duration(*a.plan) : home_s;
      const double t = a.plan ? std::clamp(plan_clock(e), 0.0, total) : 0.0;
      return fmt::format("homing 4/4: synchronized move to the home pose: {:.0f} %; about {:.0f} s left",
                         total > 0 ? 100 * t / total : 100.0, total - t);
    }
    case HomingStep::none:
      break;
  }
  return fmt::format("homing: settling at the home pose ({} corrections)", a.corrections);
}

std::optional<std::string> MoveSupervisor::throttled_progress(const Estimate& e) {
  Active& a = *active_;
  // A new step always shows; within a step, a few updates a second are what a person
  // reads (and what Status change events should carry), not one per estimate.
  constexpr double kProgressPeriod = 0.25;  // s of drive time
  // Moving down and reaching the switches is one motion, shown as one step.
  const HomingStep shown = homing_step_ == HomingStep::to_reverse ? HomingStep::move_down : homing_step_;
  const bool new_step = shown != a.reported_step;
  if (new_step) a.step_start_legs = e.legs.encoder;
  if (!new_step && e.legs.time - a.last_progress < kProgressPeriod) return std::nullopt;
  a.reported_step = shown;
  a.last_progress = e.legs.time;
  return homing_progress(e);
}

void MoveSupervisor::note_directions(const LegVector& travel) {
  // A motor travel shorter than the lash leaves the motor inside the band: only a
  // known place in the band can be moved on; an unknown one stays unknown until a
  // travel crosses the whole band.
  const LegVector& lash = config_.legs.backlash;
  const double tiny = 1.0 / config_.legs.motor_steps_per_mm;
  for (int i = 0; i < 6; ++i) {
    if (std::abs(travel[i]) <= tiny) continue;
    if (std::isnan(band_[i])) {
      if (std::abs(travel[i]) < lash[i]) continue;
      band_[i] = travel[i] > 0 ? lash[i] : 0.0;
    } else {
      band_[i] = std::clamp(band_[i] + travel[i], 0.0, lash[i]);
    }
    if (band_[i] >= lash[i]) last_direction_[i] = 1;
    else if (band_[i] <= 0) last_direction_[i] = -1;
  }
}

void MoveSupervisor::note_plan(const motion::MovePlan& plan) {
  // A plan's motor travel (take-up included) ends in its last direction of motion.
  LegVector travel;
  for (int i = 0; i < 6; ++i) {
    const auto& leg = plan.legs[static_cast<std::size_t>(i)];
    const double steps = static_cast<double>(leg.end_steps - leg.start_steps) / config_.legs.motor_steps_per_mm;
    const double lash = config_.legs.backlash[i];
    travel[i] = std::abs(steps) >= lash && leg.end_direction != 0 ? leg.end_direction * std::max(std::abs(steps), lash)
                                                                   : steps;
  }
  note_directions(travel);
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

Json MoveSupervisor::move_json() const {
  if (!active_) return last_move_;
  const Active& a = *active_;
  Json j{{"phase", to_string(phase_)},
         {"homing_step", to_string(homing_step_)},
         {"target", kin::pose_to_mm_deg(a.target)},
         {"corrections", a.corrections},
         {"recoveries", a.recoveries},
         {"max_dynamic_error_resolutions", a.max_dynamic_error},
         {"final_error_resolutions", a.final_error},
         {"max_leg_error_um", a.max_leg_error * 1e3}};
  if (a.plan) j["plan"] = plan::to_json(*a.plan);
  if (!a.via_times.empty()) {
    Json vias = Json::array();
    for (std::size_t k = 0; k < a.via_times.size(); ++k) {
      vias.push_back({{"time_s", a.via_times[k]},
                      {"passed", k < a.vias_passed},
                      {"error_resolutions", a.via_errors[k]}});
    }
    j["via_points"] = vias;
  }
  return j;
}

Json MoveSupervisor::diagnostics() const {
  return Json{{"phase", to_string(phase_)},
              {"homing_step", to_string(homing_step_)},
              {"moves", counters_.moves},
              {"completed", counters_.completed},
              {"corrections", counters_.corrections},
              {"dynamic_recoveries", counters_.dynamic_recoveries},
              {"stops", counters_.stops},
              {"aborts", counters_.aborts},
              {"limit_hits", counters_.limit_hits},
              {"faults", counters_.faults},
              {"homings", counters_.homings},
              {"supervision_rate_hz", supervision_rate_hz()},
              {"thresholds", thresholds_json()}};
}

}  // namespace hexapod::dev
