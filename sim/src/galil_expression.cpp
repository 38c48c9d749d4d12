#include "hexapod/sim/galil_expression.hpp"

#include <cctype>
#include <charconv>
#include <cmath>

namespace hexapod::sim {
namespace {

// Named apart from galil_emulator.cpp's helpers: the unity build puts both files in one unit.
bool is_upper_letter(char c) { return c >= 'A' && c <= 'Z'; }
bool is_letter(char c) { return std::isalpha(static_cast<unsigned char>(c)) != 0; }
bool is_letter_or_digit(char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0; }

std::string_view without_blanks_around(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

}  // namespace

std::optional<double> evaluate_galil_expression(std::string_view text, const GalilExpressionNames& names) {
  // The DMC evaluates left to right with no precedence; parentheses group.
  struct ExpressionParser {
    const GalilExpressionNames& names;
    std::string_view s;
    std::size_t i = 0;
    bool ok = true;

    void spaces() {
      while (i < s.size() && s[i] == ' ') ++i;
    }
    double primary() {
      spaces();
      if (i >= s.size()) {
        ok = false;
        return 0;
      }
      const char c = s[i];
      if (c == '(') {
        ++i;
        const double v = chain();
        spaces();
        if (i >= s.size() || s[i] != ')') ok = false;
        ++i;
        return v;
      }
      if (c == '-') {
        ++i;
        return -primary();
      }
      if (c == '+') {
        ++i;
        return primary();
      }
      if (std::isdigit(static_cast<unsigned char>(c)) || c == '.') {
        std::size_t end = i;
        while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '.')) ++end;
        double v = 0;
        const auto [ptr, ec] = std::from_chars(s.data() + i, s.data() + end, v);
        if (ec != std::errc() || ptr != s.data() + end) ok = false;
        i = end;
        return v;
      }
      if (c == '$') {  // hexadecimal
        std::size_t end = i + 1;
        while (end < s.size() && std::isxdigit(static_cast<unsigned char>(s[end]))) ++end;
        long long v = 0;
        const auto [ptr, ec] = std::from_chars(s.data() + i + 1, s.data() + end, v, 16);
        if (ec != std::errc() || end == i + 1) ok = false;
        (void)ptr;
        i = end;
        return static_cast<double>(v);
      }
      if (c == '_') {
        std::size_t end = i + 1;
        while (end < s.size() && is_upper_letter(s[end]) && end - i < 4) ++end;
        const auto value = names.operand(s.substr(i, end - i));
        i = end;
        if (!value) ok = false;
        return value.value_or(0);
      }
      if (c == '@') {
        std::size_t end = i + 1;
        while (end < s.size() && is_upper_letter(s[end])) ++end;
        const std::string_view name = s.substr(i + 1, end - i - 1);
        i = end;
        if (i >= s.size() || s[i] != '[') {
          ok = false;
          return 0;
        }
        ++i;
        const double v = chain();
        spaces();
        if (i >= s.size() || s[i] != ']') ok = false;
        ++i;
        if (name == "ABS") return std::abs(v);
        if (name == "INT") return std::trunc(v);
        if (name == "FRAC") return v - std::trunc(v);
        if (name == "RND") return std::round(v);
        if (name == "SQR") return v >= 0 ? std::sqrt(v) : (ok = false, 0.0);
        ok = false;
        return 0;
      }
      if (is_letter(c)) {
        std::size_t end = i;
        while (end < s.size() && is_letter_or_digit(s[end])) ++end;
        const auto value = names.variable(std::string(s.substr(i, end - i)));
        i = end;
        if (!value) ok = false;
        return value.value_or(0);
      }
      ok = false;
      return 0;
    }
    double chain() {
      double v = primary();
      while (ok) {
        spaces();
        if (i >= s.size() || s[i] == ')' || s[i] == ']') break;
        std::string_view op = s.substr(i, 1);
        if (i + 1 < s.size() && (s.substr(i, 2) == "<=" || s.substr(i, 2) == ">=" || s.substr(i, 2) == "<>")) {
          op = s.substr(i, 2);
        }
        i += op.size();
        const double r = primary();
        if (op == "+") v += r;
        else if (op == "-") v -= r;
        else if (op == "*") v *= r;
        else if (op == "/") v = r != 0 ? v / r : (ok = false, 0.0);
        else if (op == "<") v = v < r;
        else if (op == ">") v = v > r;
        else if (op == "=") v = v == r;
        else if (op == "<=") v = v <= r;
        else if (op == ">=") v = v >= r;
        else if (op == "<>") v = v != r;
        else if (op == "&") v = (v != 0) && (r != 0);
        else if (op == "|") v = (v != 0) || (r != 0);
        else ok = false;
      }
      return v;
    }
  };
  ExpressionParser parser{names, without_blanks_around(text)};
  if (parser.s.empty()) return std::nullopt;
  const double v = parser.chain();
  if (!parser.ok || parser.i < parser.s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace hexapod::sim
