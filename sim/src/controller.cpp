// The controller model's front: construction, the sensors as the controller reads them,
// the servo sample (tick), setup, digital outputs and readback. Motion profiles and
// searches are controller_motion.cpp; ECAM and PVT controller_cam.cpp.
#include "hexapod/sim/controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "controller_internal.hpp"
#include "hexapod/sim/galil_assumptions.hpp"

namespace hexapod::sim {
namespace {

constexpr std::string_view kLetters = "ABCDEFGHMN";
constexpr double kRecordVelocityScale = 64.0;  // data record velocity = 64 x TV

}  // namespace

using namespace controller_detail;

char axis_letter(int axis) {
  return axis >= 0 && axis < kControllerAxes ? kLetters[static_cast<std::size_t>(axis)] : '?';
}

std::optional<int> axis_from_letter(char letter) {
  const auto at = kLetters.find(letter);
  if (at == std::string_view::npos) return std::nullopt;
  return static_cast<int>(at);
}

Controller::Controller(Plant plant, ControllerOptions options) : plant_(std::move(plant)), options_(options) {
  cam_.interval = 256;  // EP's default: 256,0 (Galil's EP)
  const auto& legs = plant_.config().legs;
  limit_polarity_ = options_.factory_defaults ? assumed::kFactoryLimitPolarity : assumed::kM3LimitPolarity;
  for (int a = 0; a < kControllerAxes; ++a) {
    AxisSettings& s = axes_[idx(a)].settings;
    if (options_.factory_defaults) {
      s.motor_type = is_virtual_axis(a) ? 2.0 : assumed::kFactoryMotorType;
      s.microsteps = assumed::kFactoryMicrosteps;
      s.full_steps_per_rev = assumed::kFactoryFullStepsPerRev;
      s.counts_per_rev = assumed::kFactoryCountsPerRev;
    } else {
      s.motor_type = 2.0;
      s.microsteps = assumed::kM3Microsteps;
      s.full_steps_per_rev = assumed::kM3FullStepsPerRev;
      // Encoder counts per motor revolution follow from the two scales per mm.
      s.counts_per_rev = s.microsteps * s.full_steps_per_rev * legs.encoder_counts_per_mm / legs.motor_steps_per_mm;
    }
  }
  // A leg whose encoder already reads a position (started homed) gets a matching
  // step count, as if the controller had kept it; an unhomed leg reads 0 and 0.
  for (int a = 0; a < kLegs; ++a) {
    AxisModel& m = axes_[idx(a)];
    const double steps = std::round(static_cast<double>(plant_.leg(a).encoder_counts) / m.settings.counts_per_step());
    m.reference = steps;
    m.output_steps = static_cast<std::int64_t>(steps);
    m.absolute_target = m.output_steps;
  }
}

// ---- Sensors as the controller reads them ---------------------------------------

bool Controller::emits_steps(int axis) const {
  const AxisModel& m = axes_[idx(axis)];
  return !m.motor_off && std::abs(m.settings.motor_type) >= 2.0;
}

bool Controller::forward_limit_active(int axis) const {
  if (is_virtual_axis(axis)) return false;
  // G and H have nothing connected: the input is open, like a tripped NC switch.
  const bool open = leg_of_axis(axis) ? plant_.leg(axis).forward_switch_open : true;
  return limit_polarity_ > 0 ? open : !open;
}

bool Controller::reverse_limit_active(int axis) const {
  if (is_virtual_axis(axis)) return false;
  const bool open = leg_of_axis(axis) ? plant_.leg(axis).reverse_switch_open : true;
  return limit_polarity_ > 0 ? open : !open;
}

bool Controller::home_input_active(int axis) const {
  return leg_of_axis(axis) ? plant_.leg(axis).home_input_active : false;
}

std::int64_t Controller::encoder(int axis) const {
  const AxisModel& m = axes_[idx(axis)];
  if (is_virtual_axis(axis)) return static_cast<std::int64_t>(std::llround(m.reference));
  const std::int64_t raw = leg_of_axis(axis) ? plant_.leg(axis).encoder_counts : 0;
  return raw + m.encoder_offset;
}

std::int64_t Controller::position_error(int axis) const {
  if (is_virtual_axis(axis)) return 0;
  const AxisModel& m = axes_[idx(axis)];
  return static_cast<std::int64_t>(std::llround(m.reference * m.settings.counts_per_step())) - encoder(axis);
}

// ---- Time -----------------------------------------------------------------------

void Controller::tick() {
  const double master_before = unwrapped_master();
  for (int a = 0; a < kControllerAxes; ++a) {
    AxisModel& m = axes_[idx(a)];
    if (m.mode == MotionMode::cam_slave) continue;
    if (m.mode == MotionMode::pvt) {
      update_pvt(a);
    } else {
      update_profile(a);
    }
  }
  wrap_master();
  const double master_now = unwrapped_master();
  for (int a = 0; a < kRealAxes; ++a) update_slave(a, master_before, master_now);

  std::array<std::int64_t, kLegs> increments{};
  for (int a = 0; a < kControllerAxes; ++a) {
    AxisModel& m = axes_[idx(a)];
    const auto steps = static_cast<std::int64_t>(std::llround(m.reference));
    const std::int64_t increment = steps - m.output_steps;
    m.output_steps = steps;
    if (leg_of_axis(a) && emits_steps(a)) {
      // MT 2.5 / -2.5 reverse the direction line: the leg then moves against the reference.
      const bool reversed = std::abs(std::abs(m.settings.motor_type) - 2.5) < 1e-9;
      increments[idx(a)] = reversed ? -increment : increment;
    }
  }
  plant_.tick(increments, kDt);
  ++samples_;
  for (int a = 0; a < kControllerAxes; ++a) {
    after_plant(a);
    AxisModel& m = axes_[idx(a)];
    m.tv_sum += m.velocity - m.tv_window[m.tv_next];
    m.tv_window[m.tv_next] = m.velocity;
    m.tv_next = (m.tv_next + 1) % kTvSamples;
    if (m.tv_next == 0) {  // once a window: the running sum's rounding does not pile up
      m.tv_sum = 0;
      for (double v : m.tv_window) m.tv_sum += v;
    }
  }
}

void Controller::advance_samples(std::int64_t samples) {
  for (std::int64_t i = 0; i < samples; ++i) tick();
}

void Controller::advance(double seconds) {
  if (!(seconds > 0)) return;
  const double samples = seconds * kSamplesPerSecond + advance_remainder_;
  const double whole = std::floor(samples);
  advance_remainder_ = samples - whole;
  advance_samples(static_cast<std::int64_t>(whole));
}

// ---- Setup ----------------------------------------------------------------------

Status Controller::check_settable(int axis) const {
  if (!valid_axis(axis)) return fail(GalilError::unrecognized_command);
  return kOk;
}

Status Controller::set_motor_type(int axis, double type) {
  if (!valid_axis(axis) || is_virtual_axis(axis)) return fail(GalilError::unrecognized_command);
  static constexpr double kTypes[] = {1, -1, 1.5, -1.5, 2, -2, 2.5, -2.5};
  if (std::find(std::begin(kTypes), std::end(kTypes), type) == std::end(kTypes)) {
    return fail(GalilError::number_out_of_range);
  }
  if (axes_[idx(axis)].mode != MotionMode::idle) return fail(GalilError::not_valid_while_running);
  axes_[idx(axis)].settings.motor_type = type;
  return kOk;
}

Status Controller::set_limit_polarity(int polarity) {
  if (polarity != 1 && polarity != -1) return fail(GalilError::number_out_of_range);
  limit_polarity_ = polarity;
  return kOk;
}

Status Controller::set_limit_disable(int axis, int mode) {
  if (!valid_axis(axis) || is_virtual_axis(axis)) return fail(GalilError::unrecognized_command);
  if (mode < 0 || mode > 3) return fail(GalilError::number_out_of_range);
  axes_[idx(axis)].settings.limit_disable = mode;
  return kOk;
}

#define HEXAPOD_SIM_SETTER(name, field, low, high)                          \
  Status Controller::name(int axis, double value) {                         \
    if (Status s = check_settable(axis); !s.ok()) return s;                 \
    if (!in_range(value, low, high)) return fail(GalilError::number_out_of_range); \
    axes_[idx(axis)].settings.field = value;                                \
    return kOk;                                                             \
  }
HEXAPOD_SIM_SETTER(set_speed, speed, 0.0, assumed::kMaxStepRate)
// AC and DC: the controller keeps a multiple of 1024 counts/s^2, rounded down (Galil's AC, DC).
#define HEXAPOD_SIM_RATE_SETTER(name, field)                                        \
  Status Controller::name(int axis, double value) {                                \
    if (Status s = check_settable(axis); !s.ok()) return s;                        \
    if (!in_range(value, 1024.0, 1073740800.0)) return fail(GalilError::number_out_of_range); \
    axes_[idx(axis)].settings.field = std::floor(value / 1024.0) * 1024.0;         \
    return kOk;                                                                    \
  }
HEXAPOD_SIM_RATE_SETTER(set_acceleration, acceleration)
HEXAPOD_SIM_RATE_SETTER(set_deceleration, deceleration)
#undef HEXAPOD_SIM_RATE_SETTER
HEXAPOD_SIM_SETTER(set_switch_deceleration, switch_deceleration, 1024.0, 1073740800.0)
HEXAPOD_SIM_SETTER(set_home_speed, home_speed, 0.0, assumed::kMaxStepRate)
HEXAPOD_SIM_SETTER(set_smoothing, smoothing, 0.25, 64.0)
HEXAPOD_SIM_SETTER(set_microstep_resolution, microsteps, 1.0, 9999.0)
HEXAPOD_SIM_SETTER(set_full_steps_per_rev, full_steps_per_rev, 1.0, 9999.0)
HEXAPOD_SIM_SETTER(set_counts_per_rev, counts_per_rev, 1.0, 1e7)
#undef HEXAPOD_SIM_SETTER

Status Controller::set_off_on_error(int axis, bool enabled) {
  if (!valid_axis(axis) || is_virtual_axis(axis)) return fail(GalilError::unrecognized_command);
  axes_[idx(axis)].settings.off_on_error = enabled;
  return kOk;
}

Status Controller::set_error_limit(int axis, std::int64_t counts) {
  if (!valid_axis(axis) || is_virtual_axis(axis)) return fail(GalilError::unrecognized_command);
  if (counts < 1 || counts > std::numeric_limits<std::int32_t>::max()) return fail(GalilError::number_out_of_range);
  axes_[idx(axis)].settings.error_limit = counts;
  return kOk;
}

// ---- Digital outputs ----------------------------------------------------------------

Status Controller::set_output(int output, bool high) {
  if (output < 1 || output > kDigitalOutputs) return fail(GalilError::number_out_of_range);
  const auto bit = static_cast<std::uint16_t>(1u << (output - 1));
  return set_output_port(high ? (outputs_ | bit) : (outputs_ & ~bit));
}

Status Controller::set_output_port(std::int64_t bits) {
  if (bits < 0 || bits > 0xffff) return fail(GalilError::number_out_of_range);
  const auto now = static_cast<std::uint16_t>(bits);
  for (int n = 1; n <= kDigitalOutputs; ++n) {
    const auto bit = static_cast<std::uint16_t>(1u << (n - 1));
    if ((now & bit) == (outputs_ & bit)) continue;
    if (output_edges_.size() >= kMaxOutputEdges) {
      output_edges_.pop_front();
      ++output_edges_dropped_;
    }
    output_edges_.push_back(OutputEdge{n, (now & bit) != 0, samples_});
  }
  outputs_ = now;
  return kOk;
}

bool Controller::output(int output) const {
  return output >= 1 && output <= kDigitalOutputs && (outputs_ & (1u << (output - 1))) != 0;
}

// ---- Readback -------------------------------------------------------------------

AxisStatus Controller::axis(int axis) const {
  AxisStatus out;
  if (!valid_axis(axis)) return out;
  const AxisModel& m = axes_[idx(axis)];
  namespace st = protocol::galil_axis_status;
  namespace sw = protocol::galil_switch;
  out.reference_steps = static_cast<std::int64_t>(std::llround(m.reference));
  out.encoder_counts = encoder(axis);
  out.position_error = position_error(axis);
  out.velocity = m.velocity;
  out.tv = m.tv_sum / static_cast<double>(kTvSamples);
  out.target_steps = m.absolute_target;
  out.stop_code = m.stop_code;
  out.mode = m.mode;
  out.moving = m.mode != MotionMode::idle;
  out.motor_off = m.motor_off;
  out.forward_limit_active = forward_limit_active(axis);
  out.reverse_limit_active = reverse_limit_active(axis);
  out.home_input = !home_input_active(axis);
  out.cam_engaged = m.cam_engaged;
  out.pvt_segments_executed = m.pvt.executed();
  out.pvt_segments_buffered = m.pvt.buffered();

  std::uint16_t word = 0;
  if (out.moving) word |= st::move_in_progress;
  if (m.mode == MotionMode::position) {
    word |= st::position_mode;
    if (m.next == AxisModel::Next::absolute) word |= st::absolute_mode;
    if (!m.stopping && std::abs(m.velocity) < m.settings.speed && out.moving &&
        std::abs(static_cast<double>(m.target) - m.reference) <
            m.velocity * m.velocity / (2.0 * m.settings.deceleration) + 1.0) {
      word |= st::final_deceleration;
    }
  }
  if (m.mode == MotionMode::find_edge) word |= st::find_edge;
  if (m.mode == MotionMode::home) {
    word |= st::home_in_progress;
    if (m.phase >= 1) word |= st::home_phase1_done;
  }
  if (m.mode == MotionMode::find_index || m.armed == Pending::Kind::find_index) word |= st::home_phase2_done;
  if (m.velocity < 0) word |= st::negative_direction;
  if (m.mode == MotionMode::pvt) word |= st::contour_mode;
  if (out.moving && !m.stopping &&
      ((m.mode == MotionMode::position && std::abs(m.velocity) == m.settings.speed) ||
       (m.mode == MotionMode::jog && m.velocity == m.settings.jog_speed))) {
    word |= st::slewing;
  }
  if (m.stopping) word |= st::stopping;
  if (m.motor_off) word |= st::motor_off;
  out.status_word = word;

  std::uint8_t switches = sw::latch_input;
  if (!out.forward_limit_active) switches |= sw::forward_limit;
  if (!out.reverse_limit_active) switches |= sw::reverse_limit;
  if (out.home_input) switches |= sw::home;
  if (std::abs(m.settings.motor_type) >= 2.0) switches |= sw::stepper_mode;
  out.switch_byte = switches;

  std::uint8_t ts = 0;
  if (out.moving) ts |= assumed::kTsInMotion;
  if (!is_virtual_axis(axis) && std::llabs(out.position_error) > m.settings.error_limit) ts |= assumed::kTsErrorExceeded;
  if (m.motor_off) ts |= assumed::kTsMotorOff;
  if (!out.forward_limit_active) ts |= assumed::kTsForwardLimitInactive;
  if (!out.reverse_limit_active) ts |= assumed::kTsReverseLimitInactive;
  if (out.home_input) ts |= assumed::kTsHomeInput;
  out.ts_byte = ts;
  return out;
}

std::array<AxisStatus, kControllerAxes> Controller::axes() const {
  std::array<AxisStatus, kControllerAxes> out;
  for (int a = 0; a < kControllerAxes; ++a) out[idx(a)] = axis(a);
  return out;
}

protocol::GalilDataRecord Controller::data_record() const {
  protocol::GalilDataRecord record;
  record.sample_number = static_cast<std::uint16_t>(samples_ & 0xffff);
  // Inputs read high (inactive) with nothing connected; the thesis wires none.
  record.inputs.fill(0xff);
  // General outputs 1-8 and 9-16 (gclib's GDataRecord4000: output block 0 and 1).
  record.outputs[0] = static_cast<std::uint8_t>(outputs_ & 0xff);
  record.outputs[1] = static_cast<std::uint8_t>(outputs_ >> 8);
  record.s_plane.buffer_available = assumed::kPlaneBufferSegments;
  record.t_plane.buffer_available = assumed::kPlaneBufferSegments;
  record.contour_buffer = assumed::kPlaneBufferSegments;
  record.axes.resize(kRealAxes);
  for (int a = 0; a < kRealAxes; ++a) {
    const AxisStatus s = axis(a);
    protocol::GalilAxisRecord& r = record.axes[idx(a)];
    r.status = s.status_word;
    r.switches = s.switch_byte;
    r.stop_code = static_cast<std::uint8_t>(s.stop_code);
    r.reference_position = clamp_i32(s.reference_steps);
    r.motor_position = clamp_i32(s.encoder_counts);
    r.position_error = clamp_i32(s.position_error);
    r.auxiliary_position = clamp_i32(s.reference_steps);
    // Galil's record holds 64 x TV (gclib's GDataRecord4000; motorGalil divides by 64).
    r.velocity = clamp_i32(static_cast<std::int64_t>(std::llround(s.tv * kRecordVelocityScale)));
    r.user_variable = clamp_i32(axes_[idx(a)].settings.user_variable);
    r.torque = 0;
  }
  return record;
}

}  // namespace hexapod::sim
