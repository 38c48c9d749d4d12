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
        if (name == "^a") return 1000;
        const auto it = variables.find(name);
        if (it == variables.end()) return std::nullopt;
        return it->second;
      },
      [](const std::string& name, std::int64_t index) -> std::optional<double> {
        if (name == "Vc" && index >= 0 && index < 3) return 10.0 * static_cast<double>(index);
        return std::nullopt;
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

TEST(GalilExpression, ComparisonsGiveOneOrZeroAndAndOrAreBitwise) {
  EXPECT_EQ(eval("3<4"), 1);
  EXPECT_EQ(eval("3>=4"), 0);
  EXPECT_EQ(eval("3<>4"), 1);
  EXPECT_EQ(eval("(1=1)&(2=3)"), 0);
  EXPECT_EQ(eval("(1=1)|(2=3)"), 1);
  // Galil's command reference: & and | are bitwise (a logical AND would give 1, OR 1).
  EXPECT_EQ(eval("6&3"), 2);
  EXPECT_EQ(eval("5|3"), 7);
  EXPECT_EQ(eval("-1&255"), 255);  // two's complement word
  EXPECT_EQ(eval("2.5&1.75"), 0.5);  // the fraction bits too: 0x2.8000 & 0x1.C000 = 0x0.8000
}

TEST(GalilExpression, OperandsVariablesAndFunctions) {
  EXPECT_EQ(eval("_TPA+1"), 1235);
  EXPECT_EQ(eval("speed*n1"), 7500);
  EXPECT_EQ(eval("@ABS[-2]"), 2);
  EXPECT_EQ(eval("@INT[2.7]"), 2);
  EXPECT_NEAR(*eval("@FRAC[2.75]"), 0.75, 1e-12);
  EXPECT_EQ(eval("@RND[2.5]"), 3);
  EXPECT_EQ(eval("@SQR[16]"), 4);
  EXPECT_EQ(eval("@SQR[-16]"), 4);  // Galil: the root of the absolute value
  EXPECT_EQ(eval("@SIN[30]"), 0.5);  // degrees
  EXPECT_EQ(eval("@COS[60]"), 0.5);
  EXPECT_EQ(eval("@ATN[1]"), 45);
  EXPECT_EQ(eval("@ASIN[1]"), 90);
  EXPECT_EQ(eval("@ACOS[1]"), 0);
  EXPECT_EQ(eval("@TAN[45]"), 1);
  EXPECT_EQ(eval("@COM[0]"), -1);
  EXPECT_EQ(eval("7%3"), 1);
  EXPECT_EQ(eval("Vc[2]+^a"), 1020);
  EXPECT_EQ(eval("Vc[1+1]"), 20);
  EXPECT_FALSE(eval("Vc[3]"));
}

TEST(GalilExpression, ThirtyTwoDotSixteenFixedPointWorkedByHand) {
  // 0.1 is stored as round(0.1 x 65536) = 6554 sixteenths-of-a-thousandth: 6554/65536.
  EXPECT_EQ(eval("0.1"), 6554.0 / 65536.0);
  // 10/3: (10 x 65536) x 65536 / (3 x 65536) = 218453.33 -> 218453 (toward zero).
  EXPECT_EQ(eval("10/3"), 218453.0 / 65536.0);
  // 1/3*3: 21845/65536 x 3 = 65535/65536: the DMC loses the last bit.
  EXPECT_EQ(eval("1/3*3"), 65535.0 / 65536.0);
  // A product keeps 16 fraction bits, truncated toward zero: 0.5 x -1/65536 -> 0.
  EXPECT_EQ(eval("0.5*-0.0000152587890625"), 0);
  // The 32-bit integer part wraps.
  EXPECT_EQ(eval("2147483647+1"), -2147483648.0);
  // @INT and @FRAC are the word's halves (assumed): floor and a fraction 0 .. 1.
  EXPECT_EQ(eval("@INT[-2.5]"), -3);
  EXPECT_EQ(eval("@FRAC[-2.5]"), 0.5);
  // @RND rounds halves upward (assumed).
  EXPECT_EQ(eval("@RND[-2.5]"), -2);
  EXPECT_EQ(eval("@RND[-2.7]"), -3);
  // -7 % 3: the dividend's sign (assumed).
  EXPECT_EQ(eval("-7%3"), -1);
}

TEST(GalilExpression, WhatDoesNotEvaluate) {
  EXPECT_FALSE(eval(""));
  EXPECT_FALSE(eval("1/0"));
  EXPECT_FALSE(eval("@ASIN[2]"));
  EXPECT_FALSE(eval("1%0"));
  EXPECT_FALSE(eval("@LOG[2]"));
  EXPECT_FALSE(eval("_TPB"));
  EXPECT_FALSE(eval("nothing"));
  EXPECT_FALSE(eval("(1+2"));
  EXPECT_FALSE(eval("1 2"));
}

}  // namespace
}  // namespace hexapod::sim
