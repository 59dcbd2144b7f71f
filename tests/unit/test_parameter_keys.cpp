// The one table of controller keys (cstr/controller_factory.hpp): each algorithm's own keys, the
// refusal that names only them, and the help cstrctl and cstr-controller print from it.
#include <gtest/gtest.h>

#include <string>

#include "cstr/controller_factory.hpp"
#include "cstr/validation.hpp"

namespace {

using cstr::Algorithm;

std::string refusal(Algorithm a, const std::string& key, bool live) {
  try {
    cstr::requireParameterKey(a, key, live);
  } catch (const cstr::ParameterError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ParameterKeys, AnUnknownKeyListsOnlyThatAlgorithmsLiveKeys) {
  EXPECT_EQ(refusal(Algorithm::Pid, "nosuch", true),
            "unknown parameter 'nosuch' for pid; allowed: kp, ki, kd, n, setpoint_weight, u_min, u_max");
  EXPECT_EQ(refusal(Algorithm::CascadeSmc, "nosuch", true),
            "unknown parameter 'nosuch' for cascade-smc; allowed: kp, ki, setpoint_weight, u_min, u_max, lambda, eta, "
            "phi_ca");
  // At start (--set) the structural choices are keys too.
  EXPECT_EQ(refusal(Algorithm::Pid, "nosuch", false),
            "unknown parameter 'nosuch' for pid; allowed: kp, ki, kd, n, setpoint_weight, u_min, u_max, derivative_on, "
            "anti_windup");
}

TEST(ParameterKeys, AnotherAlgorithmsKeyIsRefused) {
  // lambda on pid was taken by ControllerConfig::set and reset the gains in force.
  EXPECT_NE(refusal(Algorithm::Pid, "lambda", true).find("unknown parameter 'lambda' for pid"), std::string::npos);
  EXPECT_NE(refusal(Algorithm::Pid, "switching", true).find("unknown parameter 'switching' for pid"),
            std::string::npos);
  EXPECT_NE(refusal(Algorithm::Hybrid, "ks", true).find("for hybrid"), std::string::npos);
  EXPECT_NE(refusal(Algorithm::CascadeSmc, "kd", true).find("for cascade-smc"), std::string::npos);
  EXPECT_EQ(refusal(Algorithm::ImcPid, "lambda", true), "");
  EXPECT_EQ(refusal(Algorithm::Hybrid, "switching", true), "");
  EXPECT_EQ(refusal(Algorithm::Smc, "ks", true), "");
}

TEST(ParameterKeys, StructuralChoicesAreKeysAtStartOnly) {
  EXPECT_EQ(refusal(Algorithm::Pid, "derivative_on", false), "");
  EXPECT_NE(refusal(Algorithm::Pid, "anti_windup", true).find("cannot be changed while the controller runs"),
            std::string::npos);
}

TEST(ParameterKeys, EveryKeyOfTheTableIsOneTheConfigSets) {
  for (Algorithm a : {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Smc, Algorithm::Hybrid, Algorithm::CascadeSmc}) {
    for (const cstr::ParameterKey* k : cstr::parameterKeys(a)) {
      cstr::ControllerConfig c;
      c.algorithm = a;
      const std::string choice(k->choices.substr(0, k->choices.find('|')));
      EXPECT_NO_THROW(c.set(k->name, k->choices.empty() ? "0.5" : choice)) << k->name;
      EXPECT_EQ(cstr::takesChoice(k->name), !k->choices.empty()) << k->name;
    }
  }
}

TEST(ParameterKeys, HelpListsEachAlgorithmOnItsOwnLine) {
  const std::string live = cstr::parameterKeysHelp(true);
  EXPECT_NE(live.find("  pid          kp, ki, kd, n, setpoint_weight, u_min, u_max\n"), std::string::npos) << live;
  EXPECT_NE(live.find("  hybrid       kp, ki, kd, n, setpoint_weight, u_min, u_max, lambda, preset=paper|derived, c, "
                      "k, phi, surface_n, switching=sign|sat\n"),
            std::string::npos)
      << live;
  EXPECT_NE(live.find("Set at start only (cstr-controller --set): observer_bandwidth=N, "
                      "derivative_on=error|measurement, anti_windup=none|clamping|back-calculation.\n"),
            std::string::npos)
      << live;
  const std::string start = cstr::parameterKeysHelp(false);
  EXPECT_NE(start.find("  pid          kp, ki, kd, n, setpoint_weight, u_min, u_max, derivative_on=error|measurement"),
            std::string::npos)
      << start;
  EXPECT_EQ(start.find("Set at start only"), std::string::npos) << start;
}
