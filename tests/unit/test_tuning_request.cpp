// What a tuning request means (planTuning) and what a declaration stands for (declaredController):
// the mapping cstr-controller and the historian's re-execution share. Every law's own declaration
// rebuilds the same law, bit for bit; a request's plan names the changes the law's status reports.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cstr/tuning_request.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

constexpr double kDt = 0.01;  // the sample period the stability bounds judge [min]

// A law's configuration at its defaults.
ControllerConfig law(Algorithm a) {
  ControllerConfig c;
  c.algorithm = a;
  return c;
}

double valueOf(const ParameterValues& ps, const std::string& key) {
  for (const auto& [k, v] : ps)
    if (k == key) return v;
  return std::nan("");
}

bool has(const ParameterValues& ps, const std::string& key) { return !std::isnan(valueOf(ps, key)); }

TEST(DeclaredController, EveryLawsDeclarationRebuildsTheSameLawBitForBit) {
  for (const Algorithm a :
       {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Smc, Algorithm::Hybrid, Algorithm::CascadeSmc, Algorithm::Mpc}) {
    SCOPED_TRACE(std::string(toString(a)));
    ControllerConfig c = law(a);
    if (a == Algorithm::Hybrid || a == Algorithm::Smc) c.set("switching", "sat");
    const auto declared = makeController(c)->parameters();
    const DeclaredController d = declaredController(a, declared);
    auto again = makeController(d.config);
    for (const auto& [k, v] : d.late) again->setParameter(k, v);
    EXPECT_EQ(again->parameters(), declared);
  }
}

TEST(DeclaredController, ADeclarationWithoutTheNewerKeysIsThePapersForm) {
  // A pid status from before the setpoint weight and the derivative on the measurement.
  const DeclaredController d = declaredController(Algorithm::Pid, {{"kp", 1.5}, {"ki", 2.0}, {"kd", 0.1}});
  EXPECT_EQ(d.config.derivative_on, DerivativeOn::Error);
  EXPECT_EQ(d.config.setpoint_weight, 1.0);
  ASSERT_TRUE(d.config.gains.has_value());
  EXPECT_EQ(d.config.gains->kp, 1.5);
  EXPECT_EQ(d.config.gains->ki, 2.0);
  EXPECT_EQ(d.config.gains->kd, 0.1);
  // Gains last: a declared lambda does not discard them, whatever the order.
  const DeclaredController l = declaredController(Algorithm::ImcPid, {{"kp", 1.5}, {"lambda", 0.9}});
  EXPECT_EQ(l.config.lambda, 0.9);
  ASSERT_TRUE(l.config.gains.has_value());
  EXPECT_EQ(l.config.gains->kp, 1.5);
}

TEST(TuningPlan, AGainIsRetunedAsItselfAndTheConfigInForceIsUntouched) {
  const ControllerConfig current = law(Algorithm::Pid);
  const double kp = resolveGains(current).kp * 0.8;
  const TuningPlan plan = planTuning(current, {{"kp", kp, ""}}, kDt);
  EXPECT_TRUE(plan.verdict) << plan.verdict.message;
  EXPECT_EQ(plan.changes, (ParameterValues{{"kp", kp}}));
  ASSERT_TRUE(plan.config.gains.has_value());
  EXPECT_EQ(plan.config.gains->kp, kp);  // the double itself: no text round trip
  EXPECT_FALSE(current.gains.has_value());
}

TEST(TuningPlan, LambdaActsThroughTheGainsItReDerives) {
  const ControllerConfig current = law(Algorithm::ImcPid);
  const TuningPlan plan = planTuning(current, {{"lambda", 0.8, ""}}, kDt);
  EXPECT_FALSE(has(plan.changes, "lambda"));
  const PidGains after = resolveGains(plan.config);
  EXPECT_EQ(valueOf(plan.changes, "kp"), after.kp);
  EXPECT_EQ(valueOf(plan.changes, "ki"), after.ki);
  EXPECT_NE(after.kp, resolveGains(current).kp);
}

TEST(TuningPlan, SwitchingIsRetunedUnderTheNameTheStatusReports) {
  const TuningPlan sat = planTuning(law(Algorithm::Hybrid), {{"switching", std::nan(""), "sat"}}, kDt);
  EXPECT_EQ(sat.changes, (ParameterValues{{"boundary_layer", 1.0}}));
  const TuningPlan sign = planTuning(sat.config, {{"switching", std::nan(""), "sign"}}, kDt);
  EXPECT_EQ(sign.changes, (ParameterValues{{"boundary_layer", 0.0}}));
}

TEST(TuningPlan, AnotherLawsKeyANonFiniteValueOrAWordForANumberIsRefusedByName) {
  const ControllerConfig pid = law(Algorithm::Pid);
  try {
    (void)planTuning(pid, {{"lambda", 0.8, ""}}, kDt);  // imc-pid's: on pid it would reset the gains
    FAIL() << "lambda accepted on pid";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("'lambda'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("allowed: kp"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)planTuning(pid, {{"kp", std::nan(""), ""}}, kDt), ParameterError);
  EXPECT_THROW((void)planTuning(pid, {{"kp", 1.0, "high"}}, kDt), ParameterError);
}

TEST(TuningPlan, AGainPastTheStabilityBoundIsPlannedButJudged) {
  const ControllerConfig current = law(Algorithm::Pid);
  const TuningPlan plan = planTuning(current, {{"kp", resolveGains(current).kp * 50.0, ""}}, kDt);
  EXPECT_FALSE(plan.verdict);
  EXPECT_NE(plan.verdict.message.find("kp"), std::string::npos) << plan.verdict.message;
}

TEST(ControllerConfigTypedSet, TakesNumbersAsTheyAreAndRefusesWordKeysAndUnknownOnes) {
  ControllerConfig typed = law(Algorithm::Pid), text = law(Algorithm::Pid);
  const double kp = 0.1 + 0.2;  // not a short decimal: text would have to carry 17 digits
  typed.set("kp", kp);
  text.set("kp", "0.30000000000000004");
  EXPECT_EQ(typed.gains->kp, kp);
  EXPECT_EQ(text.gains->kp, kp);
  try {
    typed.set("switching", 1.0);
    FAIL() << "a number for a word key";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("sign|sat"), std::string::npos) << e.what();
  }
  EXPECT_THROW(typed.set("nosuch", 1.0), ParameterError);
  EXPECT_THROW(typed.set("nosuch", "1"), ParameterError);
  EXPECT_THROW(typed.set("horizon", 2.5), ParameterError);  // whole numbers only
  EXPECT_THROW(typed.set("kp", INFINITY), ParameterError);
}

}  // namespace
}  // namespace cstr
