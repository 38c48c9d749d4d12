#pragma once
// The small text helpers the interpreter's files share (private to sim/src): blanks,
// character classes, splitting a command's fields, and the name rule of variables and
// arrays. Inline, so that each file of the emulator sees one definition.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hexapod/sim/axes.hpp"
#include "hexapod/sim/galil_assumptions.hpp"

namespace hexapod::sim::galil_text {

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

inline bool is_upper(char c) { return c >= 'A' && c <= 'Z'; }
inline bool is_alpha(char c) { return std::isalpha(static_cast<unsigned char>(c)) != 0; }
inline bool is_alnum(char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0; }

// Splits at `separator` outside quotes, parentheses and brackets.
inline std::vector<std::string_view> split_top(std::string_view s, char separator) {
  std::vector<std::string_view> parts;
  int depth = 0;
  bool quoted = false;
  std::size_t start = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c == '"') quoted = !quoted;
    if (quoted) continue;
    if (c == '(' || c == '[') ++depth;
    if (c == ')' || c == ']') --depth;
    if (c == separator && depth == 0) {
      parts.push_back(s.substr(start, i - start));
      start = i + 1;
    }
  }
  parts.push_back(s.substr(start));
  return parts;
}

// `word` at the start of `command`, not followed by a letter or digit ("ELSE", not "ELSEX").
inline bool starts_with_word(std::string_view command, std::string_view word) {
  if (command.substr(0, word.size()) != word) return false;
  return command.size() == word.size() || !is_alnum(command[word.size()]);
}

// A variable's or an array's name: a letter, then letters or digits, 8 at most (Galil's).
inline bool valid_name(std::string_view name) {
  return !name.empty() && name.size() <= 8 && is_alpha(name[0]) &&
         std::all_of(name.begin(), name.end(), [](char c) { return is_alnum(c); });
}

// The fields of an axis command: "a=value" for one axis (a = A-H, M, N, or * for A-H when
// `star` is allowed), or positional A, B, C...; empty when there are more fields than axes.
inline std::optional<std::vector<std::pair<int, std::string_view>>> axis_fields(std::string_view args, bool star) {
  std::vector<std::pair<int, std::string_view>> fields;
  if (args.size() >= 2 && args[1] == '=' && (axis_from_letter(args[0]) || (star && args[0] == '*'))) {
    if (args[0] == '*') {
      for (int a = 0; a < kRealAxes; ++a) fields.emplace_back(a, args.substr(2));
    } else {
      fields.emplace_back(*axis_from_letter(args[0]), args.substr(2));
    }
    return fields;
  }
  const auto parts = split_top(args, ',');
  if (parts.size() > static_cast<std::size_t>(kRealAxes)) return std::nullopt;
  for (std::size_t i = 0; i < parts.size(); ++i) fields.emplace_back(static_cast<int>(i), parts[i]);
  return fields;
}

// Answers of several axes or fields, comma separated (" 1, 2,-3").
inline std::string join_answers(const std::vector<std::string>& answers) {
  std::string text;
  for (std::size_t i = 0; i < answers.size(); ++i) {
    if (i > 0) text.push_back(',');
    text += answers[i];
  }
  return text;
}

// A value as the controller stores it: 32.16 fixed point.
inline double to_fixed_point(double value) {
  return std::round(value / assumed::kFixedPointResolution) * assumed::kFixedPointResolution;
}

}  // namespace hexapod::sim::galil_text
