// The controller model's motion: profiles (position, jog, stop), the searches (FI, HM,
// FE) and what follows the plant each sample (limits, off-on-error), motor power and
// positions, and the independent motion commands (PA, PR, JG, BG, ST, AB).
#include "hexapod/sim/controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "controller_internal.hpp"
#include "hexapod/sim/galil_assumptions.hpp"

namespace hexapod::sim {

using namespace controller_detail;

// ---- Profiles -----------------------------------------------------------------

void Controller::approach_velocity(AxisModel& m, double velocity) {
  const bool speeding_up = std::abs(velocity) > std::abs(m.velocity) && sign_of(velocity) * sign_of(m.velocity) >= 0;
  const double rate = (speeding_up ? m.settings.acceleration : m.settings.deceleration) * kDt;
  if (std::abs(velocity - m.velocity) <= rate) {
    m.velocity = velocity;
  } else {
    m.velocity += velocity > m.velocity ? rate : -rate;
  }
  m.reference += m.velocity * kDt;
}

bool Controller::approach_target(AxisModel& m, double target, double speed) {
  const double distance = target - m.reference;
  const int direction = sign_of(distance);
  if (direction == 0) {
    if (std::abs(m.velocity) <= m.settings.deceleration * kDt) {
      m.velocity = 0.0;
      return true;
    }
  }
  if (direction == 0 || m.velocity * direction < 0) {
    // Moving away from the target (a new PA behind a running move): brake first.
    approach_velocity(m, 0.0);
    return false;
  }
  const double current = std::abs(m.velocity);
  const double stop_speed = std::sqrt(2.0 * m.settings.deceleration * std::abs(distance));
  const double wanted = std::min(speed, stop_speed);
  const double next = wanted > current ? std::min(wanted, current + m.settings.acceleration * kDt) : wanted;
  if (next * kDt >= std::abs(distance)) {
    m.reference = target;
    m.velocity = 0.0;
    return true;
  }
  m.velocity = direction * next;
  m.reference += m.velocity * kDt;
  return false;
}

void Controller::start_stop(int axis, double deceleration, StopCode code) {
  AxisModel& m = axes_[idx(axis)];
  m.stopping = true;
  m.stop_deceleration = deceleration;
  m.stop_code = code;
  m.cam_engaged = false;
  m.engage_at.reset();
  m.disengage_at.reset();
}

void Controller::finish(int axis, StopCode code) {
  AxisModel& m = axes_[idx(axis)];
  m.mode = MotionMode::idle;
  m.stopping = false;
  m.velocity = 0.0;
  m.phase = 0;
  m.cam_engaged = false;
  m.stop_code = code;
  // At rest the reference is a whole step: what TD shows is where it stays.
  m.reference = std::round(m.reference);
}

void Controller::update_profile(int axis) {
  AxisModel& m = axes_[idx(axis)];
  if (m.mode == MotionMode::idle) {
    m.velocity = 0.0;
    return;
  }
  if (m.stopping) {
    const double rate = m.stop_deceleration * kDt;
    if (std::abs(m.velocity) <= rate) {
      m.velocity = 0.0;
      finish(axis, m.stop_code);
    } else {
      m.velocity -= sign_of(m.velocity) * rate;
      m.reference += m.velocity * kDt;
    }
    return;
  }
  const AxisSettings& s = m.settings;
  switch (m.mode) {
    case MotionMode::position:
      if (approach_target(m, static_cast<double>(m.target), s.speed)) finish(axis, StopCode::at_position);
      break;
    case MotionMode::jog:
      approach_velocity(m, s.jog_speed);
      break;
    case MotionMode::find_index:
      if (m.phase == 0) {
        approach_velocity(m, s.jog_speed);
      } else if (m.phase == 1) {  // index seen: stop
        approach_velocity(m, 0.0);
        if (m.velocity == 0.0) m.phase = 2;
      } else {  // back to the latched position, at HV (Galil: FI's return speed is HV)
        if (approach_target(m, m.return_target, std::max(s.home_speed, 1.0))) {
          define_zero_here(axis, m.return_target, m.latched_encoder);
          finish(axis, StopCode::homing_done);
        }
      }
      break;
    case MotionMode::home:
      if (m.phase == 0) {
        approach_velocity(m, (m.home_was_active ? 1.0 : -1.0) * s.speed);
      } else if (m.phase == 1) {
        approach_velocity(m, 0.0);
        if (m.velocity == 0.0) m.phase = 2;
      } else {
        // Phase 2 approaches the edge from the side phase 1 overshot to.
        const double direction = home_input_active(axis) ? 1.0 : -1.0;
        approach_velocity(m, direction * s.home_speed);
      }
      break;
    case MotionMode::find_edge:
      approach_velocity(m, (m.home_was_active ? 1.0 : -1.0) * s.speed);
      break;
    case MotionMode::idle:
    case MotionMode::cam_slave:
    case MotionMode::pvt:
      break;
  }
}

void Controller::define_zero_here(int axis, double reference_zero, std::int64_t encoder_zero) {
  AxisModel& m = axes_[idx(axis)];
  const double shift = std::round(reference_zero);
  m.reference -= shift;
  m.output_steps -= static_cast<std::int64_t>(shift);
  m.return_target -= shift;
  m.encoder_offset -= encoder_zero;
}

void Controller::turn_off_on_error(int axis) {
  AxisModel& m = axes_[idx(axis)];
  finish(axis, StopCode::off_on_error);
  m.motor_off = true;
  m.engage_at.reset();
  m.disengage_at.reset();
}

void Controller::after_plant(int axis) {
  AxisModel& m = axes_[idx(axis)];
  const bool home_now = home_input_active(axis);
  if (m.mode != MotionMode::idle) {
    // Limit switches stop motion into them; motion away from them is free.
    const int direction = sign_of(m.velocity);
    const bool forward_enabled = (m.settings.limit_disable & 1) == 0;
    const bool reverse_enabled = (m.settings.limit_disable & 2) == 0;
    if (direction > 0 && forward_enabled && forward_limit_active(axis) && m.stop_code != StopCode::forward_limit) {
      if (m.mode == MotionMode::cam_slave) m.mode = MotionMode::position;
      start_stop(axis, m.settings.switch_deceleration, StopCode::forward_limit);
    } else if (direction < 0 && reverse_enabled && reverse_limit_active(axis) &&
               m.stop_code != StopCode::reverse_limit) {
      if (m.mode == MotionMode::cam_slave) m.mode = MotionMode::position;
      start_stop(axis, m.settings.switch_deceleration, StopCode::reverse_limit);
    }
  }
  if (!m.stopping) {
    if (m.mode == MotionMode::find_index && m.phase == 0 && leg_of_axis(axis)) {
      const LegState& leg = plant_.leg(axis);
      if (leg.index_crossed) {
        m.latched_encoder = leg.index_latch_counts + m.encoder_offset;
        m.return_target = std::round(m.reference);
        m.phase = 1;
      }
    } else if (m.mode == MotionMode::home && home_now != m.home_was_active) {
      if (m.phase == 0) {
        m.phase = 1;
      } else if (m.phase == 2) {
        m.velocity = 0.0;
        define_zero_here(axis, m.reference, encoder(axis));
        finish(axis, StopCode::homing_done);
      }
    } else if (m.mode == MotionMode::find_edge && home_now != m.home_was_active) {
      start_stop(axis, m.settings.deceleration, StopCode::find_edge_done);
    }
  }
  m.home_was_active = home_now;
  if (m.settings.off_on_error && !m.motor_off && !is_virtual_axis(axis) &&
      std::llabs(position_error(axis)) > m.settings.error_limit) {
    turn_off_on_error(axis);
  }
}

// ---- Motor power and positions -------------------------------------------------

Status Controller::servo_here(AxisMask axes) {
  for (int a = 0; a < kControllerAxes; ++a) {
    if (has_axis(axes, a)) axes_[idx(a)].motor_off = false;
  }
  return kOk;
}

Status Controller::motor_off(AxisMask axes) {
  for (int a = 0; a < kControllerAxes; ++a) {
    if (!has_axis(axes, a)) continue;
    AxisModel& m = axes_[idx(a)];
    if (m.mode != MotionMode::idle) finish(a, StopCode::aborted);
    m.engage_at.reset();
    m.disengage_at.reset();
    m.motor_off = true;
  }
  return kOk;
}

Status Controller::define_position(int axis, std::int64_t steps) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  AxisModel& m = axes_[idx(axis)];
  if (m.mode != MotionMode::idle) return fail(GalilError::not_valid_while_running);
  m.reference = static_cast<double>(steps);
  m.output_steps = steps;
  m.absolute_target = steps;
  return kOk;
}

Status Controller::define_encoder(int axis, std::int64_t counts) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  AxisModel& m = axes_[idx(axis)];
  if (is_virtual_axis(axis)) return define_position(axis, counts);
  if (m.mode != MotionMode::idle) return fail(GalilError::not_valid_while_running);
  const std::int64_t raw = leg_of_axis(axis) ? plant_.leg(axis).encoder_counts : 0;
  m.encoder_offset = counts - raw;
  return kOk;
}

// ---- Independent motion -------------------------------------------------------

Status Controller::position_absolute(int axis, std::int64_t steps) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  AxisModel& m = axes_[idx(axis)];
  if (m.cam_engaged || m.engage_at) return fail(GalilError::ecam_axis_in_cam);
  if (m.mode != MotionMode::idle && m.mode != MotionMode::position) return fail(GalilError::not_valid_while_running);
  m.absolute_target = steps;
  m.next = AxisModel::Next::absolute;
  // A PA during a PA/PR move retargets it (as the DMC does for independent moves).
  if (m.mode == MotionMode::position && !m.stopping) m.target = steps;
  return kOk;
}

Status Controller::position_relative(int axis, std::int64_t steps) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  AxisModel& m = axes_[idx(axis)];
  if (m.cam_engaged || m.engage_at) return fail(GalilError::ecam_axis_in_cam);
  if (m.mode != MotionMode::idle) return fail(GalilError::not_valid_while_running);
  m.relative_distance = steps;
  m.next = AxisModel::Next::relative;
  return kOk;
}

Status Controller::set_user_variable(int axis, std::int64_t value) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (value < INT32_MIN || value > INT32_MAX) return fail(GalilError::number_out_of_range);
  axes_[idx(axis)].settings.user_variable = value;
  return kOk;
}

Status Controller::set_jog_speed(int axis, double steps_per_s) {
  if (Status s = check_settable(axis); !s.ok()) return s;
  if (!in_range(steps_per_s, -assumed::kMaxStepRate, assumed::kMaxStepRate)) {
    return fail(GalilError::number_out_of_range);
  }
  AxisModel& m = axes_[idx(axis)];
  if (m.cam_engaged || m.engage_at) return fail(GalilError::ecam_axis_in_cam);
  if (m.mode != MotionMode::idle && m.mode != MotionMode::jog) return fail(GalilError::not_valid_while_running);
  m.settings.jog_speed = steps_per_s;
  // JG sets the speed register too (Galil's JG): a later PR/PA runs at |JG| unless SP follows.
  m.settings.speed = std::abs(steps_per_s);
  m.next = AxisModel::Next::jog;
  return kOk;
}

Status Controller::arm_search(int axis, Pending::Kind search) {
  // HM, FI and FE arm a search for the next BG, on an axis at rest.
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (axes_[idx(axis)].mode != MotionMode::idle) return fail(GalilError::not_valid_while_running);
  axes_[idx(axis)].armed = search;
  return kOk;
}

Status Controller::home(int axis) { return arm_search(axis, Pending::Kind::home); }
Status Controller::find_index(int axis) { return arm_search(axis, Pending::Kind::find_index); }
Status Controller::find_edge(int axis) { return arm_search(axis, Pending::Kind::find_edge); }

int Controller::direction_of_next_motion(int axis) const {
  const AxisModel& m = axes_[idx(axis)];
  switch (m.armed) {
    case Pending::Kind::find_index: return sign_of(m.settings.jog_speed);
    case Pending::Kind::home:
    case Pending::Kind::find_edge: return home_input_active(axis) ? 1 : -1;
    default: break;
  }
  switch (m.next) {
    case AxisModel::Next::relative: return sign_of(static_cast<double>(m.relative_distance));
    case AxisModel::Next::absolute: return sign_of(static_cast<double>(m.absolute_target) - std::round(m.reference));
    case AxisModel::Next::jog: return sign_of(m.settings.jog_speed);
  }
  return 0;
}

Status Controller::check_can_begin(int axis) const {
  // BG and BT alike: not a cam slave, not moving, motor on.
  const AxisModel& m = axes_[idx(axis)];
  if (m.cam_engaged || m.engage_at) return fail(GalilError::ecam_axis_in_cam);
  if (m.mode != MotionMode::idle) return fail(GalilError::begin_while_running);
  if (m.motor_off) return fail(GalilError::begin_with_motor_off);
  return kOk;
}

Status Controller::begin(AxisMask axes) {
  // Every axis is checked before any starts: a refused BG moves nothing.
  for (int a = 0; a < kControllerAxes; ++a) {
    if (!has_axis(axes, a)) continue;
    if (Status s = check_can_begin(a); !s.ok()) return s;
    const AxisModel& m = axes_[idx(a)];
    const int direction = direction_of_next_motion(a);
    if (direction > 0 && (m.settings.limit_disable & 1) == 0 && forward_limit_active(a)) {
      return fail(GalilError::begin_into_limit_switch);
    }
    if (direction < 0 && (m.settings.limit_disable & 2) == 0 && reverse_limit_active(a)) {
      return fail(GalilError::begin_into_limit_switch);
    }
    const bool position_move = m.armed == Pending::Kind::none && m.next != AxisModel::Next::jog;
    if (position_move && m.settings.speed <= 0 && direction != 0) return fail(GalilError::begin_without_slew_speed);
  }
  for (int a = 0; a < kControllerAxes; ++a) {
    if (!has_axis(axes, a)) continue;
    AxisModel& m = axes_[idx(a)];
    m.stopping = false;
    m.phase = 0;
    m.stop_code = StopCode::running;
    m.home_was_active = home_input_active(a);
    switch (m.armed) {
      case Pending::Kind::find_index: m.mode = MotionMode::find_index; break;
      case Pending::Kind::home: m.mode = MotionMode::home; break;
      case Pending::Kind::find_edge: m.mode = MotionMode::find_edge; break;
      default:
        if (m.next == AxisModel::Next::jog) {
          m.mode = MotionMode::jog;
        } else {
          m.mode = MotionMode::position;
          m.target = m.next == AxisModel::Next::absolute
                         ? m.absolute_target
                         : static_cast<std::int64_t>(std::llround(m.reference)) + m.relative_distance;
          m.absolute_target = m.target;
        }
        break;
    }
    m.armed = Pending::Kind::none;
  }
  return kOk;
}

Status Controller::stop(AxisMask axes) {
  for (int a = 0; a < kControllerAxes; ++a) {
    if (!has_axis(axes, a)) continue;
    AxisModel& m = axes_[idx(a)];
    m.engage_at.reset();
    if (m.mode == MotionMode::idle || m.stopping) continue;
    if (m.mode == MotionMode::cam_slave) m.mode = MotionMode::position;
    start_stop(a, m.settings.deceleration, StopCode::stopped_by_st);
  }
  return kOk;
}

Status Controller::abort_motion() {
  for (int a = 0; a < kControllerAxes; ++a) {
    AxisModel& m = axes_[idx(a)];
    m.engage_at.reset();
    m.disengage_at.reset();
    if (m.mode != MotionMode::idle) finish(a, StopCode::aborted);
  }
  return kOk;
}

bool Controller::any_moving(AxisMask axes) const {
  for (int a = 0; a < kControllerAxes; ++a) {
    if (has_axis(axes, a) && axes_[idx(a)].mode != MotionMode::idle) return true;
  }
  return false;
}

std::int64_t Controller::relative_distance(int axis) const {
  return valid_axis(axis) ? axes_[idx(axis)].relative_distance : 0;
}

}  // namespace hexapod::sim
