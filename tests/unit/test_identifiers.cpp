// The shared validator of ids, codes and operator numbers (cstr/identifiers.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "cstr/identifiers.hpp"

using cstr::NumberRule;
using cstr::ParameterError;

namespace {
std::string errorOf(std::string_view field, std::string_view text, const NumberRule& rule = {}) {
  try {
    cstr::parseFiniteNumber(field, text, rule);
  } catch (const ParameterError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Identifiers, IdsAreLettersDigitsDashUnderscoreUpTo32) {
  // What deploy/, tests/ and docs/ use for loops and controllers.
  for (const char* id : {"R1", "R2", "pid", "imc-pid", "cascade-smc", "hybrid", "smc_2", "x", "kp", "surface_n"})
    EXPECT_TRUE(cstr::validIdentifier(id)) << id;
  EXPECT_TRUE(cstr::validIdentifier(std::string(32, 'a')));
  EXPECT_FALSE(cstr::validIdentifier(std::string(33, 'a')));
  EXPECT_FALSE(cstr::validIdentifier(""));
  for (const char* id : {"a.b", "../x", "a b", "a/b", "a\nb", "ü", "a;b"})
    EXPECT_FALSE(cstr::validIdentifier(id)) << id;
}

TEST(Identifiers, CodesAreDottedUpTo64) {
  for (const char* c : {"alarm.active.dead", "command.refused.", "failsafe.enter", "17", "setpoint.refused"})
    EXPECT_TRUE(cstr::validCode(c)) << c;
  EXPECT_TRUE(cstr::validCode(std::string(64, 'a')));
  EXPECT_FALSE(cstr::validCode(std::string(65, 'a')));
  EXPECT_FALSE(cstr::validCode(""));
  EXPECT_FALSE(cstr::validCode("alarm active"));
  EXPECT_FALSE(cstr::validCode("a/b"));
}

TEST(Identifiers, RequireIdentifierNamesFieldValueAndRule) {
  EXPECT_NO_THROW(cstr::requireIdentifier("loop", "R1"));
  try {
    cstr::requireIdentifier("loop", "R.1");
    FAIL() << "R.1 accepted";
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "loop = 'R.1' is invalid; allowed: 1..32 characters of [A-Za-z0-9_-]");
  }
  // Hostile bytes are not echoed as they are.
  try {
    cstr::requireIdentifier("controller_id", std::string("a\x1b[2Jb", 6));
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_EQ(std::string(e.what()).find('\x1b'), std::string::npos) << e.what();
  }
}

TEST(Identifiers, ParseNumberTakesTheWholeText) {
  EXPECT_DOUBLE_EQ(*cstr::parseNumber("0.85"), 0.85);
  EXPECT_DOUBLE_EQ(*cstr::parseNumber("-1e-3"), -1e-3);
  EXPECT_DOUBLE_EQ(*cstr::parseNumber("+2"), 2.0);
  EXPECT_TRUE(std::isnan(*cstr::parseNumber("nan")));
  EXPECT_TRUE(std::isinf(*cstr::parseNumber("1e999")));  // overflow: refused later as not finite
  for (const char* t : {"", " 1", "1 ", "1.0x", "abc", "1,5"}) EXPECT_FALSE(cstr::parseNumber(t)) << t;
  EXPECT_FALSE(cstr::parseNumber(std::string(257, '1')));
}

TEST(Identifiers, FiniteNumberErrorsNameFieldValueAndRange) {
  EXPECT_DOUBLE_EQ(cstr::parseFiniteNumber("--caf", "10", {0.0, 100.0, "mol/L", ""}), 10.0);
  EXPECT_DOUBLE_EQ(cstr::parseFiniteNumber("--caf", "100", {0.0, 100.0, "mol/L", ""}), 100.0);
  EXPECT_EQ(errorOf("--caf", "250", {0.0, 100.0, "mol/L", ""}), "--caf = 250 mol/L is out of range; allowed: [0, 100]");
  EXPECT_EQ(
      errorOf("setpoint VALUE", "-0.2", {0.0, std::numeric_limits<double>::infinity(), "mol/L", "(and reachable)"}),
      "setpoint VALUE = -0.2 mol/L is out of range; allowed: >= 0 (and reachable)");
  EXPECT_EQ(errorOf("tune kp", "abc"), "tune kp = 'abc' is not a number; allowed: a finite number");
  EXPECT_EQ(errorOf("tune kp", "nan"), "tune kp = 'nan' is not a finite number; allowed: a finite number");
  EXPECT_EQ(errorOf("tune kp", "-inf"), "tune kp = '-inf' is not a finite number; allowed: a finite number");
  EXPECT_EQ(errorOf("x", "5", {-std::numeric_limits<double>::infinity(), 1.0, "", ""}),
            "x = 5 is out of range; allowed: <= 1");
  // A NaN never slips through a range check.
  EXPECT_NE(errorOf("x", "nan", {0.0, 1.0, "", ""}), "");
}

TEST(Identifiers, TypedNumbersGetTheSameChecks) {
  EXPECT_DOUBLE_EQ(cstr::requireNumber("setpoint C_B", 0.5, {0.0, 10.0, "mol/L", ""}), 0.5);
  try {
    cstr::requireNumber("setpoint C_B", std::nan(""));
    FAIL() << "nan accepted";
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "setpoint C_B = 'nan' is not a finite number; allowed: a finite number");
  }
  try {
    cstr::requireNumber("disturbance C_Af", 250.0, {0.0, 100.0, "mol/L", ""});
    FAIL() << "250 accepted";
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "disturbance C_Af = 250 mol/L is out of range; allowed: [0, 100]");
  }
}
