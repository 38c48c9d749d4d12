#include "fly_scan_run.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "device_parts.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "motion_commands.hpp"
#include "plan_adapter.hpp"

namespace hexapod::dev {

namespace {

std::string axes_text(const Json& axes) {
  std::string text;
  for (const auto& [name, range] : axes.items())
    text += fmt::format("{}{} {:g} to {:g} {}", text.empty() ? "" : ", ", name, range[0].get<double>(),
                        range[1].get<double>(), unit_of(axis_index(name)));
  return text;
}

// After start-up no leg's place in its lash is known, so the line could not take it
// up: the platform then goes further back first, far enough for every leg to cross
// twice its lash in the scan's direction before the first point.
Result<motion::FlyScanPlan> with_lash_taken_up(const DeviceParts& d, const motion::FlyScanRequest& request,
                                               motion::FlyScanPlan p) {
  const kin::PoseVector dir = request.last.vector() - request.first.vector();
  const double h = 1e-3;
  const kin::Vec3 pivot = d.place.pivot();
  const kin::LegVector slope =
      (kin::leg_deltas(d.config.geometry, Pose::from_vector(request.first.vector() + h * dir), pivot) -
       kin::leg_deltas(d.config.geometry, request.first, pivot)) / h;
  double back = 0;
  for (int i = 0; i < 6; ++i)
    if (std::abs(slope[i]) > 1e-9) back = std::max(back, 2 * d.config.legs.backlash[i] / std::abs(slope[i]));
  back = std::min(back, 1.0);
  motion::FlyScanRequest further = request;
  further.line_from = Pose::from_vector(p.run_up_start.vector() - back * dir);
  further.run_up_fraction = p.run_up_fraction;
  const motion::FlyScanResult again = motion::plan_fly_scan(d.config, further);
  if (!again.ok()) return plan::refusal(again.status, again.reasons);
  const double fraction = p.run_up_fraction;
  p = again.plan;
  p.run_up_start = *further.line_from;
  p.run_up_fraction = fraction;
  return p;
}

}  // namespace

Result<Json> FlyScanRun::start(DeviceParts& d, const FlyScanArgs& args) {
  if (auto refusal = motion_refusal(d)) return *refusal;
  if (!d.drive->has_trigger_output())
    return Error{reason::kNotAllowed, "the drive (" + d.drive->describe() +
                                          ") has no trigger output: a fly scan needs one to time its triggers"};
  motion::FlyScanRequest request;
  request.first = d.place.target_of(args.first, d.place.pose());
  request.last = d.place.target_of(args.last, d.place.pose());
  request.intervals = args.intervals;
  request.interval_s = args.interval_s;
  request.start_tolerance = d.supervisor.static_thresholds().pose;
  TriggerPlan spaced = args.output;
  spaced.times = {0.0, args.interval_s};
  if (auto refusal = check_trigger_plan(spaced, 1.0 / 1024)) return Error{reason::kInvalidValue, refusal->message};
  request.plan = d.supervisor.path_request(d.estimate(), d.place.pivot(), d.settings.speed, d.settings.acceleration);
  const motion::FlyScanResult planned = motion::plan_fly_scan(d.config, request);
  if (!planned.ok()) return plan::refusal(planned.status, planned.reasons);
  motion::FlyScanPlan p = planned.plan;
  if (!d.supervisor.backlash_known()) {
    auto further = with_lash_taken_up(d, request, p);
    if (!further) return further.error();
    p = further.value();
  }
  for (const auto& [pose, part] :
       {std::pair{&p.run_up_start, "the run-up start"}, std::pair{&p.run_down_end, "the run-down end"}}) {
    const auto beyond = user_limit_reasons(d.reach(), *pose);
    if (!beyond.empty()) return Error{reason::kOutOfRange, std::string(part) + ": " + beyond.front().text};
  }
  auto approach = move_to(d, p.run_up_start);
  if (!approach) {
    Error e = approach.error();
    e.desc = "the move to the run-up start: " + e.desc;
    return e;
  }
  Run run;
  run.request = request;
  run.planned = p;
  run.output = args.output;
  run.axes = args.axes;
  run_ = std::move(run);
  Json run_up = Json::object();
  const PoseVector scanned = d.place.axes_of(request.last).vector() - d.place.axes_of(request.first).vector();
  for (const auto& [name, range] : args.axes.items()) {
    const int a = axis_index(name);
    run_up[name] = to_protocol(a, scanned[a] * p.run_up_fraction);
  }
  const double approach_s = approach.value().value("duration_s", 0.0);
  result_ = Json{{"state", "running"},         {"axes", args.axes},
                 {"intervals", request.intervals}, {"time", request.interval_s},
                 {"output", args.output.output},   {"pulse_width", args.output.pulse_width},
                 {"run_up", run_up},               {"run_up_s", p.run_up_s},
                 {"min_run_up_s", p.min_run_up_s}, {"line_duration_s", p.line.duration_s},
                 {"approach_duration_s", approach_s}};
  d.status.say("fly scan " + axes_text(args.axes) + ": moving to the run-up start");
  Json reply = result_;
  reply["message"] = fmt::format("fly scan of {} triggers: moving to the run-up start, then {:.3f} s of line move",
                                 request.intervals + 1, p.line.duration_s);
  reply["duration_s"] = approach_s + p.line.duration_s;
  return reply;
}

const char* FlyScanRun::to_string(Outcome outcome) {
  switch (outcome) {
    case Outcome::done: return "done";
    case Outcome::stopped: return "stopped";
    case Outcome::failed: return "failed";
  }
  return "failed";
}

std::string FlyScanRun::progress(const DeviceParts& d, const Run& f, std::size_t fired) const {
  const double now = d.supervisor.running_plan_time(d.estimate()).value_or(0);
  const double left = std::max(0.0, f.trigger_times.empty() ? 0.0 : f.trigger_times.back() - now);
  return fmt::format("fly scan {}: trigger {} of {}, {:.2f} s of scanning left", axes_text(f.axes), fired,
                     f.request.intervals + 1, left);
}

void FlyScanRun::step(DeviceParts& d) {
  if (!run_) return;
  Run& f = *run_;
  const std::string status = d.status.status();
  if (f.stage == Run::Stage::approach) {
    if (d.supervisor.phase() != Phase::idle) return;
    if (f.interrupted || d.status.state() != DevState::ON) {
      end(d, f.interrupted ? Outcome::stopped : Outcome::failed,
          fmt::format("{} before the line began ({})", f.interrupted ? *f.interrupted : "ended", status));
      return;
    }
    start_line(d);
    return;
  }
  if (d.supervisor.phase() != Phase::idle) {
    const double now = d.supervisor.running_plan_time(d.estimate()).value_or(0);
    const std::size_t fired =
        std::size_t(std::upper_bound(f.trigger_times.begin(), f.trigger_times.end(), now) - f.trigger_times.begin());
    if (fired != f.announced && d.status.moving() && !f.interrupted) {
      f.announced = fired;
      d.status.say(progress(d, f, fired));
    }
    return;
  }
  const bool done = !f.interrupted && d.status.state() == DevState::ON;
  end(d, done ? Outcome::done : f.interrupted ? Outcome::stopped : Outcome::failed,
      done ? "" : fmt::format("{} during the line ({})", f.interrupted ? *f.interrupted : "ended", status));
}

void FlyScanRun::start_line(DeviceParts& d) {
  Run& f = *run_;
  std::vector<double> times;
  std::shared_ptr<const motion::MovePlan> line_plan;
  const auto planner = [&](const Pose& from,
                           const motion::PlanRequest& request) -> Result<std::shared_ptr<const motion::MovePlan>> {
    motion::FlyScanRequest r = f.request;
    r.plan = request;
    r.line_from = from;
    r.run_up_fraction = f.planned.run_up_fraction;
    motion::FlyScanResult planned = motion::plan_fly_scan(d.config, r);
    if (!planned.ok()) return plan::refusal(planned.status, planned.reasons);
    TriggerPlan triggers = f.output;
    triggers.times = planned.plan.trigger_times;
    const DriveResult armed = d.drive->arm_triggers(triggers);
    if (!armed.ok()) return Error{reason::kDriveError, "the trigger output could not be armed: " + armed.message};
    times = planned.plan.trigger_times;
    line_plan = std::make_shared<const motion::MovePlan>(std::move(planned.plan.line));
    return line_plan;
  };
  auto started = d.supervisor.start_path(d.estimate(), d.place.pivot(), d.settings.speed, d.settings.acceleration,
                                         planner, /*straight=*/true);
  if (!started) {
    end(d, Outcome::failed, "the line could not start: " + started.error().desc);
    return;
  }
  f.trigger_times = std::move(times);
  f.line_plan = std::move(line_plan);
  f.line_plan_serial = d.supervisor.plan_serial();
  f.stage = Run::Stage::line;
  f.line_started = d.estimate().legs.time;
  // The line's plan time 0 is this reading: the platform stands at the run-up start
  // until the drive begins the plan. A host that reads late after that (a loaded one)
  // still has a row before the first trigger to interpolate from.
  d.recorder.ring().add(make_row(d, 0, d.estimate().pose));
  d.place.set(*d.supervisor.target());
  d.moves.all_moving();  // the approach, the run-up and the line: any axis may change
  d.status.set(DevState::MOVING, progress(d, f, 0));
}

// The line's reference pose at each edge's plan time plus the estimate's deviation
// from it, interpolated from the recorder. The deviation is small and smooth where the
// pose is not (the run-up and run-down accelerate): rows far apart on a loaded host
// still place a trigger in them on the measured path.
void FlyScanRun::end(DeviceParts& d, Outcome outcome, const std::string& why,
                     const std::optional<std::vector<double>>& known) {
  Run f = std::move(*run_);
  run_.reset();
  std::vector<double> edges;
  DriveResult got = drive_ok();
  if (known) edges = *known;
  else if (f.stage == Run::Stage::line) got = d.drive->fired_triggers(edges);
  std::size_t missing = 0;
  Json table = rows(d, f, edges, missing);
  const std::size_t planned = std::size_t(f.request.intervals) + 1;
  const bool done = outcome == Outcome::done;
  std::string message =
      done ? fmt::format("fly scan done: {} of {} triggers, {}", edges.size(), planned, axes_text(f.axes))
           : fmt::format("fly scan {}: {} of {} triggers fired; {}", to_string(outcome), edges.size(), planned, why);
  if (!got.ok()) message += "; the fired triggers could not be read: " + got.message;
  if (missing > 0) message += fmt::format("; {} trigger poses are not in the recorder", missing);
  Json columns = Json::array({"time"});
  for (std::string_view a : kin::kAxisNames) columns.push_back(std::string(a));
  result_["state"] = to_string(outcome);
  result_["message"] = message;
  result_["triggers_fired"] = edges.size();
  result_["columns"] = columns;
  result_["rows"] = table;
  result_["recorded"] = {{"from", std::isnan(f.line_started) ? Json(nullptr) : Json(f.line_started)},
                         {"to", d.estimate().legs.time}};
  spdlog::info("{}: {}", d.options.name, message);
  if (done) d.status.say(message);
}

// The drive fires the triggers on its own clock at their plan times, and the last
// reading's plan time had passed the known ones. The controller may fire more until
// the link is back and the drive stops it: the edges it kept replace the known ones
// then (amend_lost).
void FlyScanRun::fail_on_lost_link(DeviceParts& d, const std::string& cause) {
  Run& f = *run_;
  if (f.stage != Run::Stage::line) {
    end(d, Outcome::failed, "the link to the controller was lost before the line began (" + cause + ")");
    return;
  }
  const double reached = d.supervisor.running_plan_time(d.estimate()).value_or(-1);
  const std::vector<double> known(f.trigger_times.begin(),
                                  std::upper_bound(f.trigger_times.begin(), f.trigger_times.end(), reached));
  lost_ = f;
  end(d, Outcome::failed,
      fmt::format("the link to the controller was lost during the line ({}). These {} are known to have fired: "
                  "the last reading was at plan time {:.4f} s, past them (their times as planned); the "
                  "controller may have fired more before the link came back and its motion was stopped, read "
                  "from it then",
                  cause, known.size(), reached),
      known);
}

// The edges the controller fired (up to the stop that ended its motion) replace the
// ones known at the loss; a pose after the last reading before the loss is not known
// (null), the platform was not supervised then.
void FlyScanRun::amend_lost(DeviceParts& d) {
  Run f = std::move(*lost_);
  lost_.reset();
  std::vector<double> edges;
  const DriveResult got = d.drive->fired_triggers(edges);
  const std::size_t known = result_.value("triggers_fired", std::size_t(0));
  std::string message = result_.value("message", std::string());
  if (!got.ok()) {
    message += "; after the link came back its edges could not be read: " + got.message;
  } else if (edges.size() < known) {
    message += fmt::format("; after the link came back the controller reported {} edges, fewer than the {} known: "
                           "the known ones are kept", edges.size(), known);
  } else {
    std::size_t missing = 0;
    result_["rows"] = rows(d, f, edges, missing);
    result_["triggers_fired"] = edges.size();
    message = fmt::format("fly scan failed: {} of {} triggers fired, as the controller reported once the link was "
                          "back ({} known before); the link to the controller was lost during the line{}",
                          edges.size(), f.request.intervals + 1, known,
                          missing > 0 ? fmt::format("; {} trigger poses are not known (fired after the last reading "
                                                    "before the link was lost)", missing)
                                      : std::string());
  }
  result_["message"] = message;
  spdlog::warn("{}: {}", d.options.name, message);
}

// One row per edge (s of plan time): the time from the first trigger fired (as the
// drive timed it: the first row reads 0, not the first pulse's lateness against its
// planned time) and the pose there, null where the recorder does not hold it
// (`missing` counts those).
Json FlyScanRun::rows(const DeviceParts& d, const Run& f, const std::vector<double>& edges,
                      std::size_t& missing) const {
  Json out = Json::array();
  const double first = !edges.empty() ? edges.front() : f.trigger_times.empty() ? 0 : f.trigger_times.front();
  for (double edge : edges) {
    Json row = Json::array({std::round((edge - first) * 1e6) / 1e6});
    std::optional<PoseVector> axes;
    if (f.line_plan) {
      if (const auto deviation = d.recorder.ring().deviation_at_plan_time(edge, f.line_plan_serial))
        axes = d.place.axes_of(plan::reference_pose(*f.line_plan, edge)).vector() + *deviation;
    }
    if (!axes) ++missing;
    for (int a = 0; a < 6; ++a) row.push_back(axes ? Json(d.readout.axis(a, (*axes)[a])) : Json(nullptr));
    out.push_back(row);
  }
  return out;
}

}  // namespace hexapod::dev
