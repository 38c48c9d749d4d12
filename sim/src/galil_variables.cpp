// The emulator's values: the operands (_TPA, _TC...), variables and subroutine arguments,
// arrays (DM, DA, LA, name[i]=), and expressions over them (galil_expression.hpp).
#include <fmt/format.h>

#include <cmath>

#include "galil_text.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_emulator.hpp"
#include "hexapod/sim/galil_expression.hpp"

namespace hexapod::sim {

using galil_text::split_top;
using galil_text::to_fixed_point;
using galil_text::trim;
using galil_text::valid_name;
using protocol::galil_format_number;

// ---- Operands ---------------------------------------------------------------------

std::optional<double> GalilEmulator::operand(std::string_view name) const {
  // "_TC", "_TM", "_EC", "_EB", or "_XXa" with an axis letter.
  if (name == "_TC") return error_code_;
  if (name == "_TM") return 1000;
  if (name == "_EC") return controller_.cam_counter();
  if (name == "_EB") return controller_.cam_enabled() ? 1 : 0;
  if (name == "_EP") return static_cast<double>(controller_.cam_interval());
  if (name == "_JS") return program_.js_return();
  if (name == "_ED") return static_cast<double>(program_.error_line());
  if (name == "_OP") return controller_.output_port();  // outputs 1-16 (Galil's _OP)
  if (name == "_EY") return static_cast<double>(controller_.cam_cycles());
  if (name.size() != 4) return std::nullopt;
  const auto axis = axis_from_letter(name[3]);
  if (!axis) return std::nullopt;
  return axis_operand(name.substr(1, 2), *axis);
}

std::optional<double> GalilEmulator::axis_operand(std::string_view op, int axis) const {
  const AxisStatus s = controller_.axis(axis);
  const AxisSettings& set = controller_.settings(axis);
  if (op == "TP") return static_cast<double>(s.encoder_counts);
  if (op == "TD" || op == "RP") return static_cast<double>(s.reference_steps);
  if (op == "TE") return static_cast<double>(s.position_error);
  if (op == "TV") return std::round(s.tv);
  if (op == "ZA") return static_cast<double>(set.user_variable);
  if (op == "SC") return static_cast<double>(s.stop_code);
  if (op == "BG") return s.moving ? 1 : 0;
  if (op == "LF") return s.forward_limit_active ? 0 : 1;
  if (op == "LR") return s.reverse_limit_active ? 0 : 1;
  if (op == "HM") return s.home_input ? 1 : 0;
  if (op == "MO") return s.motor_off ? 1 : 0;
  if (op == "TS") return s.ts_byte;
  if (op == "BT") return static_cast<double>(s.pvt_segments_executed);
  if (op == "PA") return static_cast<double>(s.target_steps);
  if (op == "PR") return static_cast<double>(controller_.relative_distance(axis));
  if (op == "SP") return set.speed;
  if (op == "AC") return set.acceleration;
  if (op == "DC") return set.deceleration;
  if (op == "SD") return set.switch_deceleration;
  if (op == "JG") return set.jog_speed;
  if (op == "HV") return set.home_speed;
  if (op == "KS") return set.smoothing;
  if (op == "MT") return set.motor_type;
  if (op == "YA") return set.microsteps;
  if (op == "YB") return set.full_steps_per_rev;
  if (op == "YC") return set.counts_per_rev;
  if (op == "LD") return set.limit_disable;
  if (op == "OE") return set.off_on_error ? 1 : 0;
  if (op == "ER") return static_cast<double>(set.error_limit);
  if (op == "EM") return static_cast<double>(controller_.cam_cycle(axis));
  if (op == "EG") return s.cam_engaged ? 1 : 0;
  if (op == "EQ") return controller_.cam_status(axis);
  if (op == "PV") return controller_.pvt_space(axis);
  return std::nullopt;
}

GalilEmulator::Value GalilEmulator::evaluate(std::string_view text) const {
  const GalilExpressionNames names{
      [this](std::string_view name) { return operand(name); },
      [this](const std::string& name) { return variable(name); },
      [this](const std::string& name, std::int64_t index) { return array_element(name, index); },
      [this](std::string_view function, std::int64_t n) -> std::optional<double> {
        // @OUT[n]: the state of output n, 1 or 0 (Galil's command reference).
        if (function == "OUT" && n >= 1 && n <= Controller::kDigitalOutputs) return controller_.output(static_cast<int>(n)) ? 1 : 0;
        return std::nullopt;
      }};
  const std::optional<double> value = evaluate_galil_expression(text, names);
  return value ? Value{true, *value} : Value{false, 0};
}

// ---- Variables --------------------------------------------------------------------

std::optional<double> GalilEmulator::array_element(const std::string& name, std::int64_t index) const {
  const auto it = arrays_.find(name);
  if (it == arrays_.end() || index < 0 || index >= static_cast<std::int64_t>(it->second.size())) return std::nullopt;
  return it->second[static_cast<std::size_t>(index)];
}

std::optional<double> GalilEmulator::variable(const std::string& name) const {
  // ^a..^h: the arguments of the subroutine the command runs in.
  if (name.size() == 2 && name[0] == '^') {
    const GalilProgram::Arguments* args = program_.current_arguments();
    if (!args || name[1] < 'a' || name[1] > 'h') return std::nullopt;
    return (*args)[static_cast<std::size_t>(name[1] - 'a')];
  }
  // TIME: the free-running clock in servo samples (1024 per second here).
  if (name == "TIME") return static_cast<double>(controller_.sample_count());
  const auto it = variables_.find(name);
  if (it == variables_.end()) return std::nullopt;
  return it->second;
}

void GalilEmulator::define_variable(const std::string& name, double value) {
  variables_[name] = to_fixed_point(value);
}

GalilEmulator::Reply GalilEmulator::run_variable(std::string_view command) {
  // name=expression, name=?, name[index]=expression, name[index]=?.
  const std::size_t eq = command.find('=');
  if (eq == std::string_view::npos) return reject(GalilError::unrecognized_command);
  std::string_view name = trim(command.substr(0, eq));
  const std::string_view value = trim(command.substr(eq + 1));
  if (name.size() == 2 && name[0] == '^') return run_argument_assignment(name[1], value);
  if (name.find('[') != std::string_view::npos) return run_array_element(name, value);
  if (!valid_name(name)) return reject(GalilError::unrecognized_command);
  if (value == "?") {
    const auto v = variable(std::string(name));
    if (!v) return reject(GalilError::unrecognized_command);
    return Reply{true, galil_format_number(*v, mg_decimals_), false};
  }
  const Value v = evaluate(value);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  if (std::abs(v.number) > 2147483647.0) return reject(GalilError::number_out_of_range);
  variables_[std::string(name)] = to_fixed_point(v.number);
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_argument_assignment(char argument, std::string_view value) {
  // ^a..^h = expression: a subroutine's argument, inside the subroutine.
  GalilProgram::Arguments* args = program_.current_arguments();
  if (!args || argument < 'a' || argument > 'h') return reject(GalilError::unrecognized_command);
  const Value v = evaluate(value);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  (*args)[static_cast<std::size_t>(argument - 'a')] = to_fixed_point(v.number);
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_array_element(std::string_view name, std::string_view value) {
  // name[index]=expression, name[index]=?
  const std::size_t open = name.find('[');
  if (name.back() != ']') return reject(GalilError::unrecognized_command);
  const auto it = arrays_.find(trim(name.substr(0, open)));
  const Value index = evaluate(name.substr(open + 1, name.size() - open - 2));
  if (it == arrays_.end() || !index.ok) return reject(GalilError::unrecognized_command);
  const auto i = static_cast<std::int64_t>(std::floor(index.number));
  // An index outside the array (the code is assumed).
  if (i < 0 || i >= static_cast<std::int64_t>(it->second.size())) return reject(GalilError::number_out_of_range);
  if (value == "?") return Reply{true, galil_format_number(it->second[static_cast<std::size_t>(i)], mg_decimals_), false};
  const Value v = evaluate(value);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  it->second[static_cast<std::size_t>(i)] = to_fixed_point(v.number);
  return Reply{};
}

// ---- Arrays -----------------------------------------------------------------------

GalilEmulator::Reply GalilEmulator::run_array_command(const Call& call) {
  if (call.name == "LA") {
    std::string text;
    for (const auto& [array, values] : arrays_) {
      if (!text.empty()) text += "\r\n";
      text += fmt::format("{}[{}]", array, values.size());
    }
    return Reply{true, text.empty() ? std::string(" ") : text, false};
  }
  std::size_t used = 0;
  for (const auto& [array, values] : arrays_) used += values.size();
  for (std::string_view item : split_top(call.args, ',')) {
    item = trim(item);
    if (item.empty()) continue;
    const std::size_t open = item.find('[');
    if (open == std::string_view::npos || item.back() != ']') return reject(GalilError::unrecognized_command);
    const std::string_view array = trim(item.substr(0, open));
    const std::string_view size = trim(item.substr(open + 1, item.size() - open - 2));
    if (call.name == "DA") {
      // DA name[] deallocates one array, DA *[] all of them.
      if (array == "*") {
        arrays_.clear();
      } else if (const auto it = arrays_.find(array); it != arrays_.end()) {
        arrays_.erase(it);
      }
      continue;
    }
    const Value n = evaluate(size);
    if (!valid_name(array) || !n.ok) return reject(GalilError::unrecognized_command);
    const auto elements = static_cast<std::int64_t>(std::floor(n.number));
    const auto existing = arrays_.find(array);
    const std::size_t freed = existing == arrays_.end() ? 0 : existing->second.size();
    // Array space and count (the codes are assumed).
    if (elements < 1 || used - freed + static_cast<std::size_t>(elements) > kArrayElements) {
      return reject(GalilError::number_out_of_range);
    }
    if (existing == arrays_.end() && arrays_.size() >= kArrays) return reject(GalilError::number_out_of_range);
    arrays_[std::string(array)] = std::vector<double>(static_cast<std::size_t>(elements), 0.0);
    used = used - freed + static_cast<std::size_t>(elements);
  }
  return Reply{};
}

}  // namespace hexapod::sim
