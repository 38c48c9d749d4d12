#include "hexapod/devices/plan_sequencer.hpp"

#include <algorithm>
#include <cmath>

#include "hexapod/motion/controller_limits.hpp"

namespace hexapod::dev {

CamLayout cam_layout(const motion::CamMove& cam) {
  CamLayout out;
  out.interval = std::max<std::int64_t>(cam.interval_counts, 1);
  out.points = cam.motor_steps;
  const auto segments = static_cast<std::int64_t>(out.points.empty() ? 0 : out.points.size() - 1);
  // The master's travel is the table's span (N x EP: motion/ecam_fit.cpp).
  const std::int64_t span = cam.master.distance_counts;
  if (segments < motion::galil::kMaxCamSegments) {
    if (!out.points.empty()) out.points.push_back(out.points.back());  // held over the extra interval
    out.master_cycle = span + out.interval;
    out.master_end = span;
  } else {
    out.master_cycle = span;
    out.master_end = span - 1;
  }
  out.master_cycle = std::max<std::int64_t>(out.master_cycle, 2);
  return out;
}

DriveResult PlanSequencer::begin(const motion::MovePlan& plan) {
  stage_ = Stage::idle;
  plan_ = plan;
  cam_index_ = 0;
  pvt_sent_ = {};
  clock_.reset();
  if (plan_.mode == motion::ExecutionMode::ecam) {
    if (plan_.cam_moves.empty()) return {DriveStatus::rejected, "a cam move without cam tables"};
    // Everything but the start goes ahead of the take-up: one command starts the cam
    // once the take-up ends, so the host's latency in between is one round trip.
    if (auto s = port_.load_cam(plan_.cam_moves.front()); !s.ok()) return s;
    if (auto s = port_.prepare_master(plan_.cam_moves.front()); !s.ok()) return s;
  } else {
    if (auto s = port_.clear_pvt(); !s.ok()) return s;
  }
  bool taking_up = false;
  if (auto s = port_.begin_take_up(plan_.take_up, taking_up); !s.ok()) return s;
  start_stage(Stage::take_up, 0.0);
  if (taking_up) return drive_ok();
  if (auto s = start_move_proper(); !s.ok()) {
    stage_ = Stage::idle;
    return s;
  }
  return drive_ok();
}

void PlanSequencer::start_stage(Stage stage, double plan_time, double started) {
  stage_ = stage;
  // Where the controller does not say when the stage began: its clock right after the
  // start, one round trip late at most.
  clock_ = PlanClock{started >= 0 ? started : port_.now(), plan_time, std::nullopt};
}

DriveResult PlanSequencer::start_move_proper() {
  if (plan_.mode == motion::ExecutionMode::pvt) {
    if (auto s = top_up_pvt(); !s.ok()) return s;
    double started = -1;
    if (auto s = port_.begin_pvt(started); !s.ok()) return s;
    start_stage(Stage::pvt, plan_.pvt.start_time_s, started);
    return drive_ok();
  }
  return start_cam(plan_.cam_moves[cam_index_]);
}

DriveResult PlanSequencer::start_cam(const motion::CamMove& cam) {
  double started = -1;
  if (auto s = port_.start_cam(started); !s.ok()) return s;
  start_stage(Stage::cam, cam.start_time_s, started);
  return drive_ok();
}

DriveResult PlanSequencer::top_up_pvt() {
  // Before BT nothing of this move has run, and the controller's count (_BT) may still
  // be the last PVT move's: it is reset by BT, not by emptying the buffers.
  std::array<std::size_t, 6> executed{};
  if (stage_ == Stage::pvt)
    if (auto s = port_.pvt_executed(executed); !s.ok()) return s;
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const auto& segments = plan_.pvt.legs[k];
    auto& sent = pvt_sent_[k];
    const std::size_t done = executed[k];
    while (sent < segments.size() && sent - std::min(sent, done) < static_cast<std::size_t>(motion::galil::kPvtMaxBuffered)) {
      if (auto s = port_.send_pvt(i, segments[sent]); !s.ok()) return s;
      ++sent;
      if (sent == segments.size())
        if (auto s = port_.end_pvt(i); !s.ok()) return s;
    }
  }
  return drive_ok();
}

DriveResult PlanSequencer::step(double time, bool legs_moving) {
  last_step_time_ = time;
  if (!running()) return drive_ok();
  if (clock_ && clock_->stage_started < 0) clock_->stage_started = time;
  DriveResult s = advance(legs_moving);
  if (!s.ok()) stage_ = Stage::idle;
  return s;
}

DriveResult PlanSequencer::advance(bool legs_moving) {
  switch (stage_) {
    case Stage::idle: return drive_ok();
    case Stage::take_up:
      if (legs_moving) return drive_ok();
      return start_move_proper();
    case Stage::cam: {
      bool master_moving = false;
      if (auto s = port_.master_moving(master_moving); !s.ok()) return s;
      if (master_moving) return drive_ok();
      // The master ends inside its cycle, the legs at the end of the table.
      if (auto s = port_.disengage_cam(cam_layout(plan_.cam_moves[cam_index_]).master_end); !s.ok()) return s;
      if (auto s = port_.disable_cam(); !s.ok()) return s;
      if (++cam_index_ >= plan_.cam_moves.size()) {
        stage_ = Stage::idle;
        return drive_ok();
      }
      const motion::CamMove& next = plan_.cam_moves[cam_index_];
      if (auto s = port_.load_cam(next); !s.ok()) return s;
      if (auto s = port_.prepare_master(next); !s.ok()) return s;
      return start_cam(next);
    }
    case Stage::pvt:
      if (!legs_moving) {
        stage_ = Stage::idle;
        return drive_ok();
      }
      return top_up_pvt();
    case Stage::stopping: {
      bool master_moving = false;
      if (auto s = port_.master_moving(master_moving); !s.ok()) return s;
      // Engaged legs read as moving until EQ: the master standing still is the end.
      if (master_moving) return drive_ok();
      // EQ takes effect when the master reaches the given position: where it stands.
      std::int64_t here = 0;
      if (auto s = port_.master_position(here); !s.ok()) return s;
      if (auto s = port_.disengage_cam(here); !s.ok()) return s;
      (void)port_.disable_cam();  // no cam was enabled when a take-up or PVT move stopped
      stage_ = Stage::idle;
      return drive_ok();
    }
  }
  return drive_ok();
}

DriveResult PlanSequencer::stop() {
  if (stage_ == Stage::cam) {
    // The legs follow the master down its deceleration: the platform stays on the line.
    // The braking is timed after the stop is sent (the stop waits for no clock reading):
    // up to a record period late on a DMC, a few um of leg travel at full speed.
    stage_ = Stage::stopping;
    const DriveResult r = port_.stop_master();
    if (r.ok()) start_braking(port_.now(), Stage::cam, {});
    return r;
  }
  if (stage_ == Stage::pvt) {
    const double now = port_.now();
    const std::optional<double> t = now >= 0 ? plan_time(now) : std::nullopt;
    if (t) {
      stage_ = Stage::stopping;
      const motion::LegSteps decelerations = braking_together(plan_, *t);
      const DriveResult r = port_.stop_all_braking(decelerations);
      if (r.ok()) start_braking(now, Stage::pvt, decelerations);
      return r;
    }
  }
  const bool stopping_a_stage = running() && stage_ != Stage::stopping;
  if (running()) stage_ = Stage::stopping;
  const DriveResult r = port_.stop_all();
  // Each leg stops on its own (a take-up, a clock that could not be read): the plan's
  // clock stops where the stop found it.
  if (r.ok() && stopping_a_stage) start_braking(port_.now(), Stage::take_up, {});
  return r;
}

namespace {
// The motors' speeds (microsteps/s) at plan time `t` from the plan itself (the commands
// the controller is running), so that no controller's velocity filter comes into it.
std::array<double, 6> motor_speeds(const motion::MovePlan& plan, double t) {
  constexpr double h = 1e-3;  // s
  const motion::MoveSample before = motion::sample(plan, std::max(0.0, t - h)), after = motion::sample(plan, t + h);
  std::array<double, 6> speed{};
  for (int i = 0; i < 6; ++i) speed[i] = std::abs(after.motor_steps[i] - before.motor_steps[i]) / (2 * h);
  return speed;
}

// The time (s) at which a profile that never goes back reaches `position`.
double time_at_position(const motion::Profile& profile, double position) {
  double lo = 0, hi = profile.duration();
  if (position <= profile.position(lo)) return lo;
  if (position >= profile.position(hi)) return hi;
  for (int k = 0; k < 60 && hi - lo > 1e-9; ++k) {
    const double mid = 0.5 * (lo + hi);
    (profile.position(mid) < position ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
}  // namespace

void PlanSequencer::start_braking(double now, Stage stopped, const motion::LegSteps& decelerations) {
  if (!clock_ || clock_->braking) return;  // a second Stop does not move the first one's braking
  const double started = now >= 0 ? now : last_step_time_;
  if (started < 0) return;
  const std::optional<double> t = running_plan_time(started);
  if (!t) return;
  Braking b;
  b.started = started;
  b.plan_time = *t;
  if (stopped == Stage::cam && cam_index_ < plan_.cam_moves.size()) {
    const motion::CamMove& cam = plan_.cam_moves[cam_index_];
    const double u = *t - cam.start_time_s;
    b.cam = static_cast<int>(cam_index_);
    b.master_position = cam.master.profile.position(u);
    b.master_speed = cam.master.profile.velocity(u);
    b.master_deceleration = static_cast<double>(cam.master.deceleration);
  } else if (stopped == Stage::pvt) {
    // The last leg to stop ends the braking: its speed over its deceleration.
    const std::array<double, 6> speed = motor_speeds(plan_, *t);
    for (int i = 0; i < 6; ++i)
      if (decelerations[i] > 0) b.duration = std::max(b.duration, speed[i] / double(decelerations[i]));
  }
  clock_->braking = b;
}

motion::LegSteps braking_together(const motion::MovePlan& plan, double t) {
  return braking_in_one_time(motor_speeds(plan, t), plan.max_leg_acceleration * plan.steps_per_mm);
}

motion::LegSteps braking_in_one_time(const std::array<double, 6>& speeds, double maximum) {
  const double resolution = double(motion::galil::kAccelerationResolution);
  double fastest = 0;
  for (double v : speeds) fastest = std::max(fastest, std::abs(v));
  // Never below the controller's granularity, and the top a multiple of it that does
  // not exceed the maximum (rounding up would brake harder than allowed).
  const double top = std::max(resolution, std::floor(maximum / resolution) * resolution);
  motion::LegSteps out{};
  for (int i = 0; i < 6; ++i) {
    // All legs stop after fastest / maximum seconds: each brakes in proportion to its speed.
    const double wanted = fastest > 0 ? maximum * std::abs(speeds[i]) / fastest : maximum;
    out[i] = std::int64_t(std::clamp(std::round(wanted / resolution) * resolution, resolution, top));
  }
  return out;
}

std::optional<double> PlanSequencer::running_plan_time(double time) const {
  if (!clock_) return std::nullopt;
  if (clock_->stage_started < 0) return clock_->stage_plan_time;
  return clock_->stage_plan_time + (time - clock_->stage_started);
}

std::optional<double> PlanSequencer::plan_time(double time) const {
  if (!clock_ || !clock_->braking || time <= clock_->braking->started) return running_plan_time(time);
  const Braking& b = *clock_->braking;
  const double since = time - b.started;
  if (b.cam >= 0) {
    if (!(b.master_speed > 0) || !(b.master_deceleration > 0)) return b.plan_time;
    const double u = std::min(since, b.master_speed / b.master_deceleration);
    const double master = b.master_position + b.master_speed * u - 0.5 * b.master_deceleration * u * u;
    const motion::CamMove& cam = plan_.cam_moves[static_cast<std::size_t>(b.cam)];
    return cam.start_time_s + time_at_position(cam.master.profile, master);
  }
  if (!(b.duration > 0)) return b.plan_time;
  // Every leg at (1 - u / duration) of its speed: the plan's clock runs at that rate.
  const double u = std::min(since, b.duration);
  return b.plan_time + u - 0.5 * u * u / b.duration;
}

}  // namespace hexapod::dev
