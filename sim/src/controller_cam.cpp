// The controller model's ECAM (EA, EM, EP, ET, EC, EW, EB, EG, EQ, EY) with the master's
// cycles and the slaves that follow it, and its PVT buffers (PV, BT).
#include "hexapod/sim/controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "controller_internal.hpp"
#include "hexapod/sim/galil_assumptions.hpp"

namespace hexapod::sim {

using namespace controller_detail;

// ---- The ECAM master -------------------------------------------------------------

double Controller::master_position() const {
  // Slaves see the master's whole-count position, as the DMC's per-sample integer positions.
  return cam_.master ? std::round(axes_[idx(*cam_.master)].reference) : 0.0;
}

std::int64_t Controller::master_modulus() const {
  if (!cam_.enabled || !cam_.master) return 0;
  return cam_.cycle[idx(*cam_.master)];
}

double Controller::unwrapped_master() const {
  return master_position() + static_cast<double>(master_wraps_) * static_cast<double>(master_modulus());
}

bool Controller::in_master_range(std::int64_t position) const {
  const std::int64_t modulus = master_modulus();
  return modulus >= 2 && position >= 0 && position < modulus;
}

void Controller::wrap_master() {
  // Galil (EB): with ECAM enabled the master's position is modularized to its EM,
  // 0 .. EM-1; the slaves count the master's cycles.
  const std::int64_t modulus = master_modulus();
  if (modulus < 2) return;
  AxisModel& m = axes_[idx(*cam_.master)];
  const auto here = static_cast<std::int64_t>(std::llround(m.reference));
  const std::int64_t cycles = here >= 0 ? here / modulus : -((-here + modulus - 1) / modulus);
  if (cycles == 0) return;
  shift_position(*cam_.master, cycles * modulus);
  master_wraps_ += cycles;
}

void Controller::shift_position(int axis, std::int64_t steps) {
  // The position is redefined: every reading and target moves by `steps`, no step is emitted.
  AxisModel& m = axes_[idx(axis)];
  const auto shift = static_cast<double>(steps);
  m.reference -= shift;
  m.output_steps -= steps;
  m.target -= steps;
  m.absolute_target -= steps;
  m.return_target -= shift;
  if (!is_virtual_axis(axis)) m.encoder_offset -= static_cast<std::int64_t>(std::llround(shift * m.settings.counts_per_step()));
}

// ---- Slaves and PVT each sample -----------------------------------------------------

void Controller::update_slave(int axis, double master_before, double master_now) {
  AxisModel& m = axes_[idx(axis)];
  // Positions are the master's unwrapped ones (cycles counted): a position p within the
  // cycle is reached when the master passes p plus any whole number of cycles.
  const std::int64_t modulus = master_modulus();
  const auto reached = [&](std::int64_t at) {
    const double low = std::min(master_before, master_now), high = std::max(master_before, master_now);
    const double p = static_cast<double>(at);
    if (modulus < 2) return low <= p && p <= high;
    const double cycle = static_cast<double>(modulus);
    const double first = p + std::ceil((low - p) / cycle) * cycle;
    return first <= high;
  };
  if (!m.cam_engaged && m.engage_at && cam_.enabled && reached(*m.engage_at)) engage_now(axis);
  if (!m.cam_engaged || m.mode != MotionMode::cam_slave) return;
  const double target = cam_slave_target(
      axis, master_now - static_cast<double>(m.engage_wraps) * static_cast<double>(modulus));
  m.velocity = (target - m.reference) / kDt;
  m.reference = target;
  if (m.disengage_at && reached(*m.disengage_at)) {
    m.disengage_at.reset();
    finish(axis, StopCode::at_position);
  }
}

void Controller::engage_now(int axis) {
  AxisModel& m = axes_[idx(axis)];
  m.engage_at.reset();
  m.cam_engaged = true;
  m.mode = MotionMode::cam_slave;
  m.stopping = false;
  m.stop_code = StopCode::running;
  m.engage_wraps = master_wraps_;
  // Galil (EG): once engaged, the slave's position is redefined to fit within its
  // cycle, 0 .. EM-1. A slave EM of 0 (no change per cycle) redefines nothing (assumed).
  const std::int64_t cycle = cam_.cycle[idx(axis)];
  if (cycle > 0) {
    const auto here = static_cast<std::int64_t>(std::llround(m.reference));
    const std::int64_t within = ((here % cycle) + cycle) % cycle;
    if (here != within) shift_position(axis, here - within);
  }
}

void Controller::update_pvt(int axis) {
  AxisModel& m = axes_[idx(axis)];
  if (m.stopping) {
    m.mode = MotionMode::position;  // reuse the braking branch
    update_profile(axis);
    if (m.mode == MotionMode::position) m.mode = MotionMode::pvt;
    return;
  }
  const PvtBuffer::Sample sample = m.pvt.step();
  if (sample.moved) {
    m.reference = sample.position;
    m.velocity = sample.velocity;
  }
  if (sample.outcome == PvtBuffer::Sample::Outcome::done) {
    finish_pvt(axis, StopCode::pvt_done);
  } else if (sample.outcome == PvtBuffer::Sample::Outcome::buffer_empty) {
    finish_pvt(axis, StopCode::pvt_buffer_empty);
  }
}

void Controller::finish_pvt(int axis, StopCode code) {
  AxisModel& m = axes_[idx(axis)];
  finish(axis, code);
  // The move is consumed: the next PV segments start a new one (_BT keeps its count).
  m.pvt.clear();
}

// ---- ECAM -----------------------------------------------------------------------

bool Controller::cam_running() const {
  for (int a = 0; a < kRealAxes; ++a) {
    if (axes_[idx(a)].cam_engaged || axes_[idx(a)].engage_at) return true;
  }
  return false;
}

Status Controller::cam_set_master(int axis) {
  cam_.shape_changed();
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (cam_running()) return fail(GalilError::ecam_running);
  cam_.master = axis;
  return kOk;
}

Status Controller::cam_set_cycle(int axis, std::int64_t value) {
  cam_.shape_changed();
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (cam_running()) return fail(GalilError::ecam_running);
  const bool is_master = cam_.master && *cam_.master == axis;
  // Galil (EM): the master's cycle is 2 .. 8,388,607 counts; a slave's field is its
  // net change per cycle, given as an absolute value (0 .. 2,147,483,647).
  if (is_master) {
    if (value < kMinMasterCycle || value > kMaxMasterCycle) return fail(GalilError::number_out_of_range);
    if (cam_.interval > 0 && value > 256 * cam_.interval) return fail(GalilError::ecam_modulus_too_large);
  } else if (value < 0 || value > kMaxSlaveChange) {
    return fail(GalilError::number_out_of_range);
  }
  cam_.cycle[idx(axis)] = value;
  if (is_master) wrap_master();
  return kOk;
}

Status Controller::cam_set_interval(std::int64_t interval, std::int64_t start) {
  // Galil's EP may change while ECAM runs (EP,n shifts the table along the master).
  cam_.shape_changed();
  if (interval < 1 || interval > 32767) return fail(GalilError::number_out_of_range);
  if (cam_.master && cam_.cycle[idx(*cam_.master)] > 256 * interval) return fail(GalilError::ecam_modulus_too_large);
  cam_.interval = interval;
  cam_.start = start;
  return kOk;
}

Status Controller::cam_set_point(int index, int axis, std::int64_t steps) {
  cam_.shape_changed();
  if (cam_running()) return fail(GalilError::ecam_running);
  if (index < 0 || index > 256) return fail(GalilError::ecam_bad_table_index);
  if (axis < 0 || axis >= kRealAxes) return fail(GalilError::unrecognized_command);
  cam_.set_point(index, axis, steps);
  return kOk;
}

Status Controller::cam_set_counter(int index) {
  if (index < 0 || index > 256) return fail(GalilError::ecam_bad_table_index);
  cam_.counter = index;
  return kOk;
}

Status Controller::cam_append_point(const std::array<std::optional<std::int64_t>, kRealAxes>& steps) {
  cam_.shape_changed();
  if (cam_running()) return fail(GalilError::ecam_running);
  if (cam_.counter < 0 || cam_.counter > 256) return fail(GalilError::ecam_bad_table_index);
  for (int a = 0; a < kRealAxes; ++a) {
    if (steps[idx(a)]) cam_.set_point(cam_.counter, a, *steps[idx(a)]);
  }
  ++cam_.counter;
  return kOk;
}

Status Controller::cam_widen(int segment, std::int64_t width) {
  cam_.shape_changed();
  if (cam_running()) return fail(GalilError::ecam_running);
  // Segments 1-255 (Galil's EW; -1, none, is the interpreter's to skip).
  if (segment < 1 || segment > 255) return fail(GalilError::number_out_of_range);
  if (width < 1 || width > 256 * 32767) return fail(GalilError::number_out_of_range);
  cam_.widen(segment, width);
  return kOk;
}

Status Controller::cam_set_cycles(std::int64_t cycles) {
  if (cam_running()) return fail(GalilError::ecam_running);
  master_wraps_ = cycles;
  return kOk;
}

int Controller::cam_status(int axis) const {
  if (!valid_axis(axis)) return 0;
  const AxisModel& m = axes_[idx(axis)];
  if (m.cam_engaged) return m.disengage_at ? 3 : 2;
  return m.engage_at ? 1 : 0;
}

Status Controller::cam_enable(bool enabled) {
  if (!enabled) {
    if (cam_running()) return fail(GalilError::ecam_running);
    cam_.enabled = false;
    return kOk;
  }
  if (!cam_.master) return fail(GalilError::ecam_no_master);
  const std::int64_t modulus = cam_.cycle[idx(*cam_.master)];
  // The master needs its cycle (EM) before EB1 modularizes it (the code is assumed).
  if (modulus < kMinMasterCycle) return fail(GalilError::number_out_of_range);
  if (cam_.interval > 0 && modulus > 256 * cam_.interval) return fail(GalilError::ecam_modulus_too_large);
  if (cam_.interval == 0) cam_.interval = 1;
  cam_.shape_changed();
  cam_.enabled = true;
  wrap_master();
  return kOk;
}

Status Controller::cam_engage(int axis, std::int64_t at) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (!cam_.enabled) return fail(GalilError::ecam_not_enabled);
  if (axis >= kRealAxes || (cam_.master && *cam_.master == axis)) return fail(GalilError::number_out_of_range);
  AxisModel& m = axes_[idx(axis)];
  if (m.cam_engaged || m.engage_at) return fail(GalilError::ecam_axis_in_cam);
  if (m.mode != MotionMode::idle) return fail(GalilError::not_valid_while_running);
  if (m.motor_off) return fail(GalilError::begin_with_motor_off);
  m.disengage_at.reset();
  // Galil (EG): a position outside the master's range engages at once.
  if (in_master_range(at)) {
    m.engage_at = at;
  } else {
    engage_now(axis);
  }
  // A master already standing at the engage position engages the slave now (assumed).
  const double master = unwrapped_master();
  update_slave(axis, master, master);
  return kOk;
}

Status Controller::cam_disengage(int axis, std::int64_t at) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (axis >= kRealAxes) return fail(GalilError::number_out_of_range);
  AxisModel& m = axes_[idx(axis)];
  if (m.engage_at && !m.cam_engaged) {
    m.engage_at.reset();
    return kOk;
  }
  if (!m.cam_engaged) return kOk;
  // Galil (EQ): a position outside the master's range disengages at once.
  if (!in_master_range(at)) {
    m.disengage_at.reset();
    finish(axis, StopCode::at_position);
    return kOk;
  }
  m.disengage_at = at;
  const double master = unwrapped_master();
  update_slave(axis, master, master);
  return kOk;
}

Status Controller::load_cam(const CamTable& table) {
  if (cam_running()) return fail(GalilError::ecam_running);
  if (!valid_axis(table.master)) return fail(GalilError::ecam_no_master);
  if (table.interval < 1 || table.interval > 32767) return fail(GalilError::number_out_of_range);
  if (table.points.empty() || table.points.size() > 257) return fail(GalilError::ecam_bad_table_index);
  if (table.master_cycle < kMinMasterCycle || table.master_cycle > kMaxMasterCycle) {
    return fail(GalilError::number_out_of_range);
  }
  if (table.master_cycle > 256 * table.interval) return fail(GalilError::ecam_modulus_too_large);
  for (int a = 0; a < kRealAxes; ++a) {
    const std::int64_t change = table.slave_change_per_cycle[idx(a)];
    if (a != table.master && (change < 0 || change > kMaxSlaveChange)) return fail(GalilError::number_out_of_range);
  }
  if (has_axis(table.slaves, table.master)) return fail(GalilError::number_out_of_range);
  cam_ = CamMemory{};
  cam_.master = table.master;
  cam_.cycle[idx(table.master)] = table.master_cycle;
  for (int a = 0; a < kRealAxes; ++a) {
    if (a != table.master) cam_.cycle[idx(a)] = table.slave_change_per_cycle[idx(a)];
  }
  cam_.interval = table.interval;
  cam_.start = table.start;
  for (std::size_t i = 0; i < table.points.size(); ++i) {
    for (int a = 0; a < kRealAxes; ++a) {
      if (has_axis(table.slaves, a)) cam_.set_point(static_cast<int>(i), a, table.points[i][idx(a)]);
    }
  }
  cam_.counter = static_cast<int>(table.points.size());
  cam_.enabled = true;
  wrap_master();
  return kOk;
}

double Controller::cam_slave_target(int axis, double master) const { return cam_.slave_target(axis, master); }

std::optional<std::int64_t> Controller::cam_point(int index, int axis) const {
  return cam_.point(index, axis);
}

std::int64_t Controller::cam_cycle(int axis) const { return valid_axis(axis) ? cam_.cycle[idx(axis)] : 0; }

// ---- PVT ------------------------------------------------------------------------

Status Controller::pvt_add(int axis, const PvtSegment& segment) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  if (segment.samples < 1 || segment.samples > assumed::kPvtMaxSegmentSamples) {
    return fail(GalilError::number_out_of_range);
  }
  AxisModel& m = axes_[idx(axis)];
  if (m.pvt.end_marked()) return fail(GalilError::not_valid_while_running);
  if (m.pvt.buffered() >= assumed::kPvtBufferSegments) return fail(GalilError::number_out_of_range);
  m.pvt.add(segment);
  return kOk;
}

Status Controller::pvt_end(int axis) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  axes_[idx(axis)].pvt.mark_end();
  return kOk;
}

Status Controller::pvt_clear(int axis) {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  AxisModel& m = axes_[idx(axis)];
  if (m.mode == MotionMode::pvt) return fail(GalilError::not_valid_while_running);
  m.pvt.clear();
  return kOk;
}

Status Controller::pvt_begin(AxisMask axes) {
  for (int a = 0; a < kControllerAxes; ++a) {
    if (!has_axis(axes, a)) continue;
    if (Status s = check_can_begin(a); !s.ok()) return s;
  }
  for (int a = 0; a < kControllerAxes; ++a) {
    if (!has_axis(axes, a)) continue;
    AxisModel& m = axes_[idx(a)];
    m.pvt.begin(std::round(m.reference));
    m.mode = MotionMode::pvt;
    m.stopping = false;
    m.stop_code = StopCode::pvt_running;
  }
  pvt_began_sample_ = samples_;
  return kOk;
}

int Controller::pvt_space(int axis) const {
  return valid_axis(axis) ? assumed::kPvtBufferSegments - axes_[idx(axis)].pvt.buffered() : 0;
}

std::int64_t Controller::pvt_segments_executed(int axis) const {
  return valid_axis(axis) ? axes_[idx(axis)].pvt.executed() : 0;
}

}  // namespace hexapod::sim
