// MG: the message command's items (strings, expressions, formatters) and how a number
// shows under each formatter (Galil's MG: {Fm.n} {Zm.n} {$m.n} {Sn} {N} {^n}).
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "galil_text.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_emulator.hpp"
#include "hexapod/sim/galil_expression.hpp"

namespace hexapod::sim {

using galil_text::split_top;
using galil_text::trim;
using protocol::galil_format_number;

namespace {
// One MG formatter (Galil's MG: {Fm.n} {Zm.n} {$m.n} {Sn} {N} {^n}).
struct MgFormat {
  char kind = 0;  // 'F', 'Z', '$', 'S', 'N', '^'
  int whole = 0, decimals = 0;
};
std::optional<MgFormat> parse_mg_format(std::string_view spec) {
  if (spec.empty()) return std::nullopt;
  MgFormat f;
  f.kind = static_cast<char>(std::toupper(static_cast<unsigned char>(spec[0])));
  const std::string rest(spec.substr(1));
  const auto number = [](const std::string& t, int& out) {
    if (t.empty() || !std::all_of(t.begin(), t.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
      return false;
    out = std::atoi(t.c_str());
    return true;
  };
  switch (f.kind) {
    case 'N': return rest.empty() ? std::optional(f) : std::nullopt;
    case '^':
    case 'S': return number(rest, f.whole) && f.whole <= (f.kind == 'S' ? 6 : 255) ? std::optional(f) : std::nullopt;
    case 'F':
    case 'Z':
    case '$': {
      const std::size_t dot = rest.find('.');
      if (dot == std::string::npos) return number(rest, f.whole) ? std::optional(f) : std::nullopt;
      if (!number(rest.substr(0, dot), f.whole) || !number(rest.substr(dot + 1), f.decimals)) return std::nullopt;
      f.decimals = std::min(f.decimals, f.kind == '$' ? 4 : 4);
      return f;
    }
    default: return std::nullopt;
  }
}

// A number as a formatter shows it (the choices Galil leaves open are assumed, docs/galil.md).
std::string format_mg_number(double value, const std::optional<MgFormat>& f, int default_decimals) {
  if (!f) return galil_format_number(value, default_decimals);
  if (f->kind == 'F' || f->kind == 'Z') {
    std::string text = galil_format_number(value, f->decimals);
    if (f->kind == 'Z') return text.front() == ' ' ? text.substr(1) : text;  // no padding, no sign place
    // F: right-aligned in the sign, m integer digits, the point and n decimals.
    const std::size_t width = 1 + static_cast<std::size_t>(f->whole) + (f->decimals > 0 ? 1 + f->decimals : 0);
    return text.size() < width ? std::string(width - text.size(), ' ') + text : text;
  }
  const std::int64_t word = galil_fixed::from_double(value) & ((std::int64_t{1} << 48) - 1);
  if (f->kind == '$') {
    // $: the 32.16 word in hexadecimal, m digits of the integer half, n of the fraction.
    std::string text = fmt::format("${:0{}X}", static_cast<std::uint64_t>(word >> 16), std::max(f->whole, 1));
    if (f->decimals > 0) text += fmt::format(".{:04X}", static_cast<unsigned>(word & 0xffff)).substr(0, 1 + f->decimals);
    return text;
  }
  // S: the word's bytes as characters, most significant first, up to n of them.
  std::string text;
  for (int k = 0; k < f->whole; ++k) {
    const auto c = static_cast<char>((word >> (40 - 8 * k)) & 0xff);
    if (c == 0) break;
    text.push_back(c);
  }
  return text;
}
}  // namespace

GalilEmulator::Reply GalilEmulator::run_message(std::string_view args, std::string& out, bool& line_end) {
  // Items separated by commas: strings in quotes, expressions, and formatters in
  // braces. A number's formatter follows it (Galil's MG: `MG x {F3.2}`); one before it
  // applies too (the form older programs use). {N} drops the line end, {^n} is the
  // character n.
  out.clear();
  line_end = true;
  bool previous_was_number = false;
  std::optional<MgFormat> leading;
  for (std::string_view item : split_top(args, ',')) {
    item = trim(item);
    std::optional<double> number;
    std::optional<MgFormat> format = leading;
    leading.reset();
    while (!item.empty()) {
      if (item.front() == '{') {
        const std::size_t close = item.find('}');
        if (close == std::string_view::npos) return reject(GalilError::unrecognized_command);
        const auto f = parse_mg_format(item.substr(1, close - 1));
        if (!f) return reject(GalilError::unrecognized_command);
        item = trim(item.substr(close + 1));
        if (f->kind == 'N') {
          line_end = false;
        } else if (f->kind == '^') {
          out.push_back(static_cast<char>(f->whole));
          previous_was_number = false;
        } else if (number) {
          format = f;
        } else {
          leading = f;
        }
        continue;
      }
      if (item.front() == '"') {
        const std::size_t close = item.find('"', 1);
        if (close == std::string_view::npos) return reject(GalilError::unrecognized_command);
        out.append(item.substr(1, close - 1));
        previous_was_number = false;
        item = trim(item.substr(close + 1));
        continue;
      }
      if (number) return reject(GalilError::unrecognized_command);  // two values without a comma
      const std::size_t brace = item.find('{');
      const Value v = evaluate(item.substr(0, brace));
      if (!v.ok) return reject(GalilError::unrecognized_command);
      number = v.number;
      if (leading) format = leading, leading.reset();
      item = brace == std::string_view::npos ? std::string_view{} : trim(item.substr(brace));
    }
    if (!number) continue;
    const std::string text = format_mg_number(*number, format, mg_decimals_);
    // Numbers stay apart: a negative one after another gets a space for its sign.
    if (previous_was_number && !text.empty() && text.front() == '-') out.push_back(' ');
    out += text;
    previous_was_number = true;
  }
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_mg(const Call& call) {
  std::string text;
  bool line_end = true;
  Reply reply = run_message(call.args, text, line_end);
  if (!reply.ok) return reply;
  if (call.from_program) {
    send_unsolicited(line_end ? text + "\r\n" : text);
    return Reply{};
  }
  // An empty message still answers its line end; {N} answers none (binary: as is).
  if (!line_end) return Reply{true, text, true};
  return Reply{true, text.empty() ? std::string(" ") : text, false};
}

}  // namespace hexapod::sim
