#pragma once
// The DMC's expressions, as its commands take them: numbers (`12.5`, `$1F`), operands
// (`_TPA`), variables, functions (`@ABS[x]`, `@INT`, `@FRAC`, `@RND`, `@SQR`) and the
// operators + - * / < > = <= >= <> & |, evaluated left to right with no precedence;
// parentheses group. Pure: the names are looked up through the caller's functions.
#include <functional>
#include <optional>
#include <string>
#include <string_view>

namespace hexapod::sim {

struct GalilExpressionNames {
  // "_TC", "_TPA"...: the value of an operand, or none if there is no such operand.
  std::function<std::optional<double>(std::string_view)> operand;
  // "speed": the value of a variable, or none if it is not defined.
  std::function<std::optional<double>(const std::string&)> variable;
};

// The value of `text` (surrounding blanks and tabs ignored), or none when it does not parse,
// names an unknown operand or variable, divides by zero, takes the root of a negative
// number or is not finite.
std::optional<double> evaluate_galil_expression(std::string_view text, const GalilExpressionNames& names);

}  // namespace hexapod::sim
