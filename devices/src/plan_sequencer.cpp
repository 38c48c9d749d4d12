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
  clock_ = PlanClock{started >= 0 ? started : port_.now(), plan_time};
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
    stage_ = Stage::stopping;
    return port_.stop_master();
  }
  if (stage_ == Stage::pvt) {
    const double now = port_.now();
    const std::optional<double> t = now >= 0 ? plan_time(now) : std::nullopt;
    if (t) {
      stage_ = Stage::stopping;
      return port_.stop_all_braking(braking_together(plan_, *t));
    }
  }
  if (running()) stage_ = Stage::stopping;
  return port_.stop_all();
}

motion::LegSteps braking_together(const motion::MovePlan& plan, double t) {
  // The motors' speeds from the plan itself (the commands the controller is running),
  // so that no controller's velocity filter comes into it.
  constexpr double h = 1e-3;  // s
  const motion::MoveSample before = motion::sample(plan, std::max(0.0, t - h)), after = motion::sample(plan, t + h);
  std::array<double, 6> speed{};
  for (int i = 0; i < 6; ++i) speed[i] = std::abs(after.motor_steps[i] - before.motor_steps[i]) / (2 * h);
  return braking_in_one_time(speed, plan.max_leg_acceleration * plan.steps_per_mm);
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

std::optional<double> PlanSequencer::plan_time(double time) const {
  if (!clock_) return std::nullopt;
  if (clock_->stage_started < 0) return clock_->stage_plan_time;
  return clock_->stage_plan_time + (time - clock_->stage_started);
}

}  // namespace hexapod::dev
