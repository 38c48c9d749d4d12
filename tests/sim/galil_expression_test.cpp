// The DMC's expressions on their own: left to right with no precedence, parentheses,
// numbers, operands, variables and functions, and what does not evaluate.
#include <gtest/gtest.h>

#include <map>
#include <string>

#include "hexapod/sim/galil_expression.hpp"

namespace hexapod::sim {
namespace {

std::optional<double> eval(std::string_view text) {
  static const std::map<std::string, double> variables = {{"speed", 2500}, {"n1", 3}};
  const GalilExpressionNames names{
      [](std::string_view name) -> std::optional<double> {
        if (name == "_TPA") return 1234;
        return std::nullopt;
      },
      [](const std::string& name) -> std::optional<double> {
        const auto it = variables.find(name);
        if (it == variables.end()) return std::nullopt;
        return it->second;
      }};
  return evaluate_galil_expression(text, names);
}

TEST(GalilExpression, NumbersInDecimalAndHexadecimal) {
  EXPECT_EQ(eval("12.5"), 12.5);
  EXPECT_EQ(eval("  -3 \t"), -3);
  EXPECT_EQ(eval("$1F"), 31);
}

TEST(GalilExpression, LeftToRightWithNoPrecedence) {
  EXPECT_EQ(eval("1+2*3"), 9);
  EXPECT_EQ(eval("1+(2*3)"), 7);
  EXPECT_EQ(eval("10/4"), 2.5);
}

TEST(GalilExpression, ComparisonsAndLogicGiveOneOrZero) {
  EXPECT_EQ(eval("3<4"), 1);
  EXPECT_EQ(eval("3>=4"), 0);
  EXPECT_EQ(eval("3<>4"), 1);
  EXPECT_EQ(eval("(1=1)&(2=3)"), 0);
  EXPECT_EQ(eval("(1=1)|(2=3)"), 1);
}

TEST(GalilExpression, OperandsVariablesAndFunctions) {
  EXPECT_EQ(eval("_TPA+1"), 1235);
  EXPECT_EQ(eval("speed*n1"), 7500);
  EXPECT_EQ(eval("@ABS[-2]"), 2);
  EXPECT_EQ(eval("@INT[2.7]"), 2);
  EXPECT_NEAR(*eval("@FRAC[2.75]"), 0.75, 1e-12);
  EXPECT_EQ(eval("@RND[2.5]"), 3);
  EXPECT_EQ(eval("@SQR[16]"), 4);
}

TEST(GalilExpression, WhatDoesNotEvaluate) {
  EXPECT_FALSE(eval(""));
  EXPECT_FALSE(eval("1/0"));
  EXPECT_FALSE(eval("@SQR[-1]"));
  EXPECT_FALSE(eval("@LOG[2]"));
  EXPECT_FALSE(eval("_TPB"));
  EXPECT_FALSE(eval("nothing"));
  EXPECT_FALSE(eval("(1+2"));
  EXPECT_FALSE(eval("1 2"));
}

}  // namespace
}  // namespace hexapod::sim
