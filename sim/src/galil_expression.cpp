#include "hexapod/sim/galil_expression.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <numbers>

#include "galil_text.hpp"

namespace hexapod::sim {
namespace {

using galil_text::is_alnum;
using galil_text::is_alpha;
using galil_text::is_upper;
using galil_text::trim;

constexpr std::int64_t kWordBit = std::int64_t{1} << 47;  // sign bit of the 48-bit word
constexpr double kDegree = std::numbers::pi / 180.0;

}  // namespace

namespace galil_fixed {

std::int64_t wrap(std::int64_t raw) {
  const auto u = static_cast<std::uint64_t>(raw + kWordBit) & ((std::uint64_t{1} << 48) - 1);
  return static_cast<std::int64_t>(u) - kWordBit;
}

std::int64_t from_double(double value) {
  if (!std::isfinite(value)) return 0;
  const double scaled = std::round(value * static_cast<double>(kOne));
  // Values far outside the word wrap as an integer would (fmod keeps it exact enough).
  const double word = 281474976710656.0;  // 2^48
  const double reduced = std::fmod(scaled, word);
  return wrap(static_cast<std::int64_t>(reduced));
}

std::int64_t multiply(std::int64_t a, std::int64_t b) {
  const __int128 product = static_cast<__int128>(a) * static_cast<__int128>(b);
  // Keep 16 fraction bits, truncated toward zero (assumed: galil_assumptions.hpp).
  const __int128 kept = product / kOne;
  return wrap(static_cast<std::int64_t>(kept & ((static_cast<__int128>(1) << 64) - 1)));
}

std::optional<std::int64_t> divide(std::int64_t a, std::int64_t b) {
  if (b == 0) return std::nullopt;
  const __int128 quotient = (static_cast<__int128>(a) * kOne) / b;
  return wrap(static_cast<std::int64_t>(quotient & ((static_cast<__int128>(1) << 64) - 1)));
}

}  // namespace galil_fixed

namespace {

namespace fx = galil_fixed;

// The DMC evaluates left to right with no precedence; parentheses group. Values are
// 32.16 words (galil_fixed).
struct ExpressionParser {
  const GalilExpressionNames& names;
  std::string_view s;
  std::size_t i = 0;
  bool ok = true;

  void spaces() {
    while (i < s.size() && s[i] == ' ') ++i;
  }
  std::int64_t fail() {
    ok = false;
    return 0;
  }
  std::int64_t looked_up(const std::optional<double>& value) {
    if (!value) return fail();
    return fx::from_double(*value);
  }
  std::int64_t bracketed();
  std::int64_t function(std::string_view name, std::int64_t raw);
  std::int64_t primary();
  std::int64_t decimal();
  std::int64_t hexadecimal();
  std::int64_t named();
  std::int64_t chain();
  std::int64_t apply(std::string_view op, std::int64_t v, std::int64_t r);
};

// "[expression]" after a name.
std::int64_t ExpressionParser::bracketed() {
  if (i >= s.size() || s[i] != '[') return fail();
  ++i;
  const std::int64_t v = chain();
  spaces();
  if (i >= s.size() || s[i] != ']') return fail();
  ++i;
  return v;
}

std::int64_t ExpressionParser::function(std::string_view name, std::int64_t raw) {
  const double v = fx::to_double(raw);
  if (name == "ABS") return fx::wrap(raw < 0 ? -raw : raw);
  // @INT and @FRAC split the word: integer part toward minus infinity, fraction
  // 0 .. 1 (assumed: the two halves of the two's complement word).
  if (name == "INT") return raw - (raw & (fx::kOne - 1));
  if (name == "FRAC") return raw & (fx::kOne - 1);
  // @RND: to the nearest integer, halves upward (assumed).
  if (name == "RND") return fx::wrap(((raw + fx::kOne / 2) >> 16) << 16);
  // @SQR: the root of the absolute value (Galil: @SQR takes the absolute value).
  if (name == "SQR") return fx::from_double(std::sqrt(std::abs(v)));
  if (name == "SIN") return fx::from_double(std::sin(v * kDegree));
  if (name == "COS") return fx::from_double(std::cos(v * kDegree));
  if (name == "TAN") return fx::from_double(std::tan(v * kDegree));
  if (name == "ATN") return fx::from_double(std::atan(v) / kDegree);
  if (name == "ASIN") return std::abs(v) <= 1 ? fx::from_double(std::asin(v) / kDegree) : fail();
  if (name == "ACOS") return std::abs(v) <= 1 ? fx::from_double(std::acos(v) / kDegree) : fail();
  // @COM: bitwise complement of the 32-bit integer part (assumed).
  if (name == "COM") return fx::wrap((~(raw >> 16)) * fx::kOne);
  if (names.io_function) return looked_up(names.io_function(name, raw >> 16));
  return fail();
}

std::int64_t ExpressionParser::primary() {
  spaces();
  if (i >= s.size()) return fail();
  const char c = s[i];
  if (c == '(') {
    ++i;
    const std::int64_t v = chain();
    spaces();
    if (i >= s.size() || s[i] != ')') return fail();
    ++i;
    return v;
  }
  if (c == '-') {
    ++i;
    return fx::wrap(-primary());
  }
  if (c == '+') {
    ++i;
    return primary();
  }
  if (std::isdigit(static_cast<unsigned char>(c)) || c == '.') return decimal();
  if (c == '$') return hexadecimal();
  return named();
}

std::int64_t ExpressionParser::decimal() {
  std::size_t end = i;
  while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '.')) ++end;
  double v = 0;
  const auto [ptr, ec] = std::from_chars(s.data() + i, s.data() + end, v);
  if (ec != std::errc() || ptr != s.data() + end) ok = false;
  i = end;
  // A literal must fit the 32-bit integer part (assumed: refused, not wrapped).
  if (!(std::abs(v) < 2147483648.0)) return fail();
  return fx::from_double(v);
}

std::int64_t ExpressionParser::hexadecimal() {
  // $1F: the integer part in hexadecimal.
  std::size_t end = i + 1;
  while (end < s.size() && std::isxdigit(static_cast<unsigned char>(s[end]))) ++end;
  long long v = 0;
  const auto [ptr, ec] = std::from_chars(s.data() + i + 1, s.data() + end, v, 16);
  if (ec != std::errc() || end == i + 1) ok = false;
  (void)ptr;
  i = end;
  return fx::wrap(static_cast<std::int64_t>(v) * fx::kOne);
}

std::int64_t ExpressionParser::named() {
  // An operand (_TPA), an argument (^a .. ^h), a function (@ABS[x]), an array element
  // (name[i]) or a variable.
  const char c = s[i];
  if (c == '_') {
    std::size_t end = i + 1;
    while (end < s.size() && is_upper(s[end]) && end - i < 4) ++end;
    const auto value = names.operand(s.substr(i, end - i));
    i = end;
    return looked_up(value);
  }
  if (c == '^') {
    if (i + 1 >= s.size() || s[i + 1] < 'a' || s[i + 1] > 'h') return fail();
    const std::string name(s.substr(i, 2));
    i += 2;
    return looked_up(names.variable(name));
  }
  if (c == '@') {
    std::size_t end = i + 1;
    while (end < s.size() && is_upper(s[end])) ++end;
    const std::string_view name = s.substr(i + 1, end - i - 1);
    i = end;
    const std::int64_t argument = bracketed();
    if (!ok) return 0;
    return function(name, argument);
  }
  if (!is_alpha(c)) return fail();
  std::size_t end = i;
  while (end < s.size() && is_alnum(s[end])) ++end;
  const std::string name(s.substr(i, end - i));
  i = end;
  if (i < s.size() && s[i] == '[') {
    const std::int64_t index = bracketed();
    if (!ok || !names.array_element) return fail();
    return looked_up(names.array_element(name, index >> 16));
  }
  return looked_up(names.variable(name));
}

std::int64_t ExpressionParser::chain() {
  std::int64_t v = primary();
  while (ok) {
    spaces();
    if (i >= s.size() || s[i] == ')' || s[i] == ']') break;
    std::string_view op = s.substr(i, 1);
    if (i + 1 < s.size() && (s.substr(i, 2) == "<=" || s.substr(i, 2) == ">=" || s.substr(i, 2) == "<>")) {
      op = s.substr(i, 2);
    }
    i += op.size();
    const std::int64_t r = primary();
    if (!ok) break;
    v = apply(op, v, r);
  }
  return v;
}

std::int64_t ExpressionParser::apply(std::string_view op, std::int64_t v, std::int64_t r) {
  const std::int64_t one = fx::kOne;
  if (op == "+") return fx::wrap(v + r);
  if (op == "-") return fx::wrap(v - r);
  if (op == "*") return fx::multiply(v, r);
  if (op == "/") {
    const auto q = fx::divide(v, r);
    return q ? *q : fail();
  }
  if (op == "%") {
    // The remainder of the division, with the dividend's sign (assumed).
    return r == 0 ? fail() : v % r;
  }
  if (op == "<") return v < r ? one : 0;
  if (op == ">") return v > r ? one : 0;
  if (op == "=") return v == r ? one : 0;
  if (op == "<=") return v <= r ? one : 0;
  if (op == ">=") return v >= r ? one : 0;
  if (op == "<>") return v != r ? one : 0;
  if (op == "&") return v & r;  // bitwise on the 32.16 word (Galil: & is bitwise)
  if (op == "|") return v | r;
  return fail();
}

}  // namespace

std::optional<double> evaluate_galil_expression(std::string_view text, const GalilExpressionNames& names) {
  ExpressionParser parser{names, trim(text)};
  if (parser.s.empty()) return std::nullopt;
  const std::int64_t v = parser.chain();
  if (!parser.ok || parser.i < parser.s.size()) return std::nullopt;
  return galil_fixed::to_double(v);
}

}  // namespace hexapod::sim
