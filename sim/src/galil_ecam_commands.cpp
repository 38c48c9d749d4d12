// The ECAM commands (Galil's EA, EM, EP, ET, EC, EB, EG, EQ, EW and EY) over the
// controller's cam (controller.hpp, cam_memory.hpp): one handler each.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "galil_text.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace hexapod::sim {

using galil_text::axis_fields;
using galil_text::join_answers;
using galil_text::split_top;
using galil_text::trim;
using protocol::galil_format_integer;

bool GalilEmulator::evaluate_integer(std::string_view text, std::int64_t& out) const {
  const Value v = evaluate(text);
  if (!v.ok) return false;
  out = std::llround(v.number);
  return true;
}

GalilEmulator::Reply GalilEmulator::run_ecam(std::string_view name, std::string_view raw_args) {
  const std::string_view args = trim(raw_args);
  if (name == "EA") return run_ecam_master(args);
  if (name == "EP") return run_ecam_interval(args);
  if (name == "EC") return run_ecam_counter(args);
  if (name == "EB") return run_ecam_enable(args);
  if (name == "EW") return run_ecam_widen(args);
  if (name == "ET") return run_ecam_table(args);
  return run_ecam_axes(name, args);  // EM, EG, EQ
}

GalilEmulator::Reply GalilEmulator::run_ecam_master(std::string_view args) {
  if (args == "?") {
    const auto master = controller_.cam_master();
    return Reply{true, master ? std::string(1, axis_letter(*master)) : std::string(" 0"), false};
  }
  if (args.size() != 1 || !axis_from_letter(args[0])) return reject(GalilError::number_out_of_range);
  const Status s = controller_.cam_set_master(*axis_from_letter(args[0]));
  return s.ok() ? Reply{} : reject(s.error);
}

GalilEmulator::Reply GalilEmulator::run_ecam_interval(std::string_view args) {
  Controller& c = controller_;
  const auto fields = split_top(args, ',');
  if (trim(fields[0]) == "?") {
    return Reply{true, fmt::format("{},{}", galil_format_integer(c.cam_interval()), galil_format_integer(c.cam_start())), false};
  }
  // EP m,n; EP,n keeps the interval and shifts the start (Galil's EP).
  std::int64_t interval = c.cam_interval(), start = c.cam_start();
  if (!trim(fields[0]).empty() && !evaluate_integer(fields[0], interval)) return reject(GalilError::unrecognized_command);
  if (fields.size() > 1 && !trim(fields[1]).empty() && !evaluate_integer(fields[1], start)) {
    return reject(GalilError::unrecognized_command);
  }
  const Status s = c.cam_set_interval(interval, start);
  return s.ok() ? Reply{} : reject(s.error);
}

GalilEmulator::Reply GalilEmulator::run_ecam_counter(std::string_view args) {
  if (args == "?") return Reply{true, galil_format_integer(controller_.cam_counter()), false};
  std::int64_t index = 0;
  if (!evaluate_integer(args, index)) return reject(GalilError::unrecognized_command);
  const Status s = controller_.cam_set_counter(static_cast<int>(std::clamp<std::int64_t>(index, -1, 257)));
  return s.ok() ? Reply{} : reject(s.error);
}

GalilEmulator::Reply GalilEmulator::run_ecam_enable(std::string_view args) {
  if (args == "?") return Reply{true, galil_format_integer(controller_.cam_enabled() ? 1 : 0), false};
  std::int64_t on = 0;
  if (!evaluate_integer(args, on) || (on != 0 && on != 1)) return reject(GalilError::number_out_of_range);
  const Status s = controller_.cam_enable(on == 1);
  return s.ok() ? Reply{} : reject(s.error);
}

GalilEmulator::Reply GalilEmulator::run_ecam_widen(std::string_view args) {
  const auto fields = split_top(args, ',');
  // EW m1,n1[,m2,n2] (Galil's EW): at most two segments, each 1-255, -1 for none.
  if (fields.size() > 4) return reject(GalilError::number_out_of_range);
  if (fields.size() != 2 && fields.size() != 4) return reject(GalilError::unrecognized_command);
  std::array<std::int64_t, 4> v{};
  for (std::size_t i = 0; i < fields.size(); ++i)
    if (!evaluate_integer(fields[i], v[i])) return reject(GalilError::unrecognized_command);
  for (std::size_t i = 0; i + 1 < fields.size(); i += 2)  // both checked before either widens
    if (v[i] != -1 && (v[i] < 1 || v[i] > 255)) return reject(GalilError::number_out_of_range);
  for (std::size_t i = 0; i + 1 < fields.size(); i += 2) {
    if (v[i] == -1) continue;
    const Status s = controller_.cam_widen(static_cast<int>(v[i]), v[i + 1]);
    if (!s.ok()) return reject(s.error);
  }
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_ecam_table(std::string_view args) {
  Controller& c = controller_;
  // ET[i]=a,b,... (A-H positional), ET[i]=? (query), ET=a,b,... (at EC, then EC+1).
  std::optional<int> index;
  std::string_view rest = args;
  if (!rest.empty() && rest[0] == '[') {
    const std::size_t close = rest.find(']');
    if (close == std::string_view::npos) return reject(GalilError::unrecognized_command);
    std::int64_t i = 0;
    if (!evaluate_integer(rest.substr(1, close - 1), i)) return reject(GalilError::unrecognized_command);
    if (i < 0 || i > 256) return reject(GalilError::ecam_bad_table_index);
    index = static_cast<int>(i);
    rest = trim(rest.substr(close + 1));
  }
  // ET n,n,... without '=' writes at EC too (Galil's ET).
  if (!rest.empty() && rest[0] == '=') {
    rest = trim(rest.substr(1));
  } else if (index || rest.empty()) {
    return reject(GalilError::unrecognized_command);
  }
  const auto fields = split_top(rest, ',');
  if (fields.size() > static_cast<std::size_t>(kRealAxes)) return reject(GalilError::unrecognized_command);
  if (index && trim(fields[0]) == "?") {
    std::vector<std::int64_t> values;
    for (int a = 0; a < kRealAxes; ++a) values.push_back(c.cam_point(*index, a).value_or(0));
    return Reply{true, protocol::galil_format_integers(values), false};
  }
  std::array<std::optional<std::int64_t>, kRealAxes> row{};
  for (std::size_t a = 0; a < fields.size(); ++a) {
    if (trim(fields[a]).empty()) continue;
    std::int64_t v = 0;
    if (!evaluate_integer(fields[a], v)) return reject(GalilError::unrecognized_command);
    row[a] = v;
  }
  if (!index) {
    const Status s = c.cam_append_point(row);
    return s.ok() ? Reply{} : reject(s.error);
  }
  if (c.cam_running()) return reject(GalilError::ecam_running);
  for (int a = 0; a < kRealAxes; ++a) {
    if (!row[static_cast<std::size_t>(a)]) continue;
    const Status s = c.cam_set_point(*index, a, *row[static_cast<std::size_t>(a)]);
    if (!s.ok()) return reject(s.error);
  }
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_ecam_axes(std::string_view name, std::string_view args) {
  Controller& c = controller_;
  // EM, EG, EQ: "a=value" or positional A-H.
  const auto fields = axis_fields(args, false);
  if (!fields) return reject(GalilError::unrecognized_command);
  if (fields->size() == 1 && trim(fields->front().second).empty() && name != "EM") {
    return reject(GalilError::unrecognized_command);
  }
  std::vector<std::string> answers;
  for (const auto& [axis, text] : *fields) {
    const std::string_view value = trim(text);
    if (value.empty()) continue;
    if (value == "?") {
      if (name == "EM") answers.push_back(galil_format_integer(c.cam_cycle(axis)));
      else if (name == "EG") answers.push_back(galil_format_integer(c.axis(axis).cam_engaged ? 1 : 0));
      continue;
    }
    std::int64_t v = 0;
    if (!evaluate_integer(value, v)) return reject(GalilError::unrecognized_command);
    const Status s = name == "EM" ? c.cam_set_cycle(axis, v) : name == "EG" ? c.cam_engage(axis, v) : c.cam_disengage(axis, v);
    if (!s.ok()) return reject(s.error);
  }
  if (answers.empty()) return Reply{};
  return Reply{true, join_answers(answers), false};
}

GalilEmulator::Reply GalilEmulator::run_ey(const Call& call) {
  // EY n / EY ?: the ECAM cycle count (Galil's EY).
  if (call.args == "?") return Reply{true, galil_format_integer(controller_.cam_cycles()), false};
  const Value v = evaluate(call.args);
  if (call.args.empty() || !v.ok) return reject(GalilError::unrecognized_command);
  const Status s = controller_.cam_set_cycles(std::llround(v.number));
  if (!s.ok()) return reject(s.error);
  return Reply{};
}

}  // namespace hexapod::sim
