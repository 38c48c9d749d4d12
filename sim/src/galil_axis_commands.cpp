// The per-axis commands: settings with one value per axis (SP, AC, PA...), commands over a
// list of axes (BG, ST, TP...), and PV's segments.
#include <fmt/format.h>

#include <functional>
#include <utility>

#include "galil_text.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_assumptions.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace hexapod::sim {

using galil_text::axis_fields;
using galil_text::join_answers;
using galil_text::split_top;
using galil_text::trim;
using protocol::galil_format_integer;
using protocol::galil_format_number;

namespace {

// One per-axis setting: how it is set, read back, and how many decimals its reply shows.
struct Setting {
  std::function<Status(int, double)> set;
  std::function<double(int)> get;
  int decimals;
};

// The setting a mnemonic of the axis_setting family names (galil_mnemonics.hpp).
std::optional<Setting> find_setting(Controller& c, std::string_view name) {
  const auto round_set = [](auto fn) {
    return [fn](int a, double v) { return fn(a, static_cast<std::int64_t>(std::llround(v))); };
  };
  Setting setting;
  if (name == "SP") setting = {[&c](int a, double v) { return c.set_speed(a, v); }, [&c](int a) { return c.settings(a).speed; }, 0};
  else if (name == "AC") setting = {[&c](int a, double v) { return c.set_acceleration(a, v); }, [&c](int a) { return c.settings(a).acceleration; }, 0};
  else if (name == "DC") setting = {[&c](int a, double v) { return c.set_deceleration(a, v); }, [&c](int a) { return c.settings(a).deceleration; }, 0};
  else if (name == "SD") setting = {[&c](int a, double v) { return c.set_switch_deceleration(a, v); }, [&c](int a) { return c.settings(a).switch_deceleration; }, 0};
  else if (name == "JG") setting = {[&c](int a, double v) { return c.jog(a, v); }, [&c](int a) { return c.settings(a).jog_speed; }, 0};
  else if (name == "HV") setting = {[&c](int a, double v) { return c.set_home_speed(a, v); }, [&c](int a) { return c.settings(a).home_speed; }, 0};
  else if (name == "KS") setting = {[&c](int a, double v) { return c.set_smoothing(a, v); }, [&c](int a) { return c.settings(a).smoothing; }, assumed::kFractionalSettingDecimals};
  else if (name == "YA") setting = {[&c](int a, double v) { return c.set_microstep_resolution(a, v); }, [&c](int a) { return c.settings(a).microsteps; }, 0};
  else if (name == "YB") setting = {[&c](int a, double v) { return c.set_full_steps_per_rev(a, v); }, [&c](int a) { return c.settings(a).full_steps_per_rev; }, 0};
  else if (name == "YC") setting = {[&c](int a, double v) { return c.set_counts_per_rev(a, v); }, [&c](int a) { return c.settings(a).counts_per_rev; }, 0};
  else if (name == "MT") setting = {[&c](int a, double v) { return c.set_motor_type(a, v); }, [&c](int a) { return c.settings(a).motor_type; }, assumed::kFractionalSettingDecimals};
  else if (name == "LD") setting = {[&c](int a, double v) { return c.set_limit_disable(a, static_cast<int>(std::llround(v))); }, [&c](int a) { return static_cast<double>(c.settings(a).limit_disable); }, 0};
  else if (name == "OE") setting = {[&c](int a, double v) { return v == 0 || v == 1 ? c.set_off_on_error(a, v != 0) : Status{GalilError::number_out_of_range}; }, [&c](int a) { return c.settings(a).off_on_error ? 1.0 : 0.0; }, 0};
  else if (name == "ZA") setting = {round_set([&c](int a, std::int64_t v) { return c.set_user_variable(a, v); }), [&c](int a) { return static_cast<double>(c.settings(a).user_variable); }, 0};
  else if (name == "ER") setting = {round_set([&c](int a, std::int64_t v) { return c.set_error_limit(a, v); }), [&c](int a) { return static_cast<double>(c.settings(a).error_limit); }, 0};
  else if (name == "PA") setting = {round_set([&c](int a, std::int64_t v) { return c.position_absolute(a, v); }), [&c](int a) { return static_cast<double>(c.axis(a).target_steps); }, 0};
  else if (name == "PR") setting = {round_set([&c](int a, std::int64_t v) { return c.position_relative(a, v); }), [&c](int a) { return static_cast<double>(c.relative_distance(a)); }, 0};
  else if (name == "DP") setting = {round_set([&c](int a, std::int64_t v) { return c.define_position(a, v); }), [&c](int a) { return static_cast<double>(c.axis(a).reference_steps); }, 0};
  else if (name == "DE") setting = {round_set([&c](int a, std::int64_t v) { return c.define_encoder(a, v); }), [&c](int a) { return static_cast<double>(c.axis(a).encoder_counts); }, 0};
  else return std::nullopt;
  return setting;
}

}  // namespace

GalilEmulator::Reply GalilEmulator::run_axis_setting(std::string_view name, std::string_view args) {
  const std::optional<Setting> found = find_setting(controller_, name);
  if (!found) return reject(GalilError::unrecognized_command);
  const Setting& setting = *found;
  const auto format = [&](double v) {
    return setting.decimals == 0 ? galil_format_integer(std::llround(v)) : galil_format_number(v, setting.decimals);
  };
  // Fields: "a=value" for one axis (a = A-H, M, N or * for A-H), or positional A, B, C...
  const auto fields = axis_fields(args, true);
  if (!fields) return reject(GalilError::unrecognized_command);
  std::vector<std::string> answers;
  for (const auto& [axis, text] : *fields) {
    const std::string_view value = trim(text);
    if (value.empty()) continue;
    if (value == "?") {
      answers.push_back(format(setting.get(axis)));
      continue;
    }
    const Value v = evaluate(value);
    if (!v.ok) return reject(GalilError::unrecognized_command);
    const Status s = setting.set(axis, v.number);
    if (!s.ok()) return reject(s.error);
  }
  if (answers.empty()) return Reply{};
  return Reply{true, join_answers(answers), false};
}

GalilEmulator::Reply GalilEmulator::run_axis_list(std::string_view name, std::string_view args) {
  AxisMask mask = 0;
  for (char c : args) {
    if (c == ' ' || c == ',') continue;
    const auto axis = axis_from_letter(c);
    if (!axis) return reject(GalilError::unrecognized_command);
    mask = static_cast<AxisMask>(mask | axis_bit(*axis));
  }
  const bool none = mask == 0;
  Controller& c = controller_;
  const auto reply_status = [this](Status s) { return s.ok() ? Reply{} : reject(s.error); };
  if (name == "BG") return reply_status(c.begin(none ? kRealAxesMask : mask));
  if (name == "ST") return reply_status(c.stop(none ? kAllAxes : mask));
  if (name == "SH") return reply_status(c.servo_here(none ? kAllAxes : mask));
  if (name == "MO") return reply_status(c.motor_off(none ? kAllAxes : mask));
  if (name == "BT") {
    if (none) {
      for (int a = 0; a < kControllerAxes; ++a) {
        if (c.axis(a).pvt_segments_buffered > 0) mask = static_cast<AxisMask>(mask | axis_bit(a));
      }
    }
    return reply_status(c.pvt_begin(mask));
  }
  if (name == "HM" || name == "FI" || name == "FE") {
    for (int a = 0; a < kControllerAxes; ++a) {
      if (!has_axis(none ? kRealAxesMask : mask, a)) continue;
      const Status s = name == "HM" ? c.home(a) : name == "FI" ? c.find_index(a) : c.find_edge(a);
      if (!s.ok()) return reject(s.error);
    }
    return Reply{};
  }
  // Readback: A-H unless axes are named. The field is chosen once, not per axis.
  using Field = std::int64_t (*)(const AxisStatus&);
  Field field = nullptr;
  if (name == "TP") field = [](const AxisStatus& s) { return s.encoder_counts; };
  else if (name == "TD" || name == "RP") field = [](const AxisStatus& s) { return s.reference_steps; };
  else if (name == "TE") field = [](const AxisStatus& s) { return s.position_error; };
  else if (name == "TV") field = [](const AxisStatus& s) -> std::int64_t { return std::llround(s.tv); };
  else if (name == "TS") field = [](const AxisStatus& s) -> std::int64_t { return s.ts_byte; };
  else if (name == "SC") field = [](const AxisStatus& s) { return static_cast<std::int64_t>(s.stop_code); };
  std::vector<std::int64_t> values;
  for (int a = 0; a < kControllerAxes && field; ++a) {
    if (has_axis(none ? kRealAxesMask : mask, a)) values.push_back(field(c.axis(a)));
  }
  return Reply{true, protocol::galil_format_integers(values), false};
}

GalilEmulator::Reply GalilEmulator::run_pv(const Call& call) {
  const std::string_view rest = call.args;
  // PVa=distance,velocity,samples
  if (rest.size() < 2 || rest[1] != '=') return reject(GalilError::unrecognized_command);
  const auto axis = axis_from_letter(rest[0]);
  if (!axis) return reject(GalilError::unrecognized_command);
  // Galil's PV: t = 0 ends the move (PVa=,,0 or 0,0,0), t = -1 clears the buffer, and a t
  // left out is the axis' previous t (none before any: TC 6, assumed).
  const auto fields = split_top(rest.substr(2), ',');
  if (fields.size() < 2 || fields.size() > 3) return reject(GalilError::unrecognized_command);
  std::array<std::optional<double>, 3> values{};
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (trim(fields[i]).empty()) continue;
    const Value v = evaluate(fields[i]);
    if (!v.ok) return reject(GalilError::unrecognized_command);
    values[i] = v.number;
  }
  int& last_t = pv_last_samples_[static_cast<std::size_t>(*axis)];
  const double t = values[2] ? *values[2] : last_t;
  Status s;
  if (values[2] && t == -1) {
    s = controller_.pvt_clear(*axis);
  } else if (values[2] && t == 0 && values[0].value_or(0) == 0 && values[1].value_or(0) == 0) {
    s = controller_.pvt_end(*axis);  // a distance or speed with t = 0 is a segment of no time: TC 6
  } else if (!values[0] || !values[1] || t < 1) {
    s = Status{values[0] && values[1] ? GalilError::number_out_of_range : GalilError::unrecognized_command};
  } else {
    s = controller_.pvt_add(*axis, PvtSegment{std::llround(*values[0]), std::llround(*values[1]),
                                              static_cast<int>(std::llround(t))});
    if (s.ok()) last_t = static_cast<int>(std::llround(t));
  }
  if (!s.ok()) return reject(s.error);
  return Reply{};
}

}  // namespace hexapod::sim
