// Sliding surface S = de/dt + c e (paper eq. 27-28), the switching term K sgn(S) / K sat(S/phi)
// (eq. 29), the hybrid U = U_PID + U_D (eq. 25, section 7), and the factory that builds them.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cstr/controller_factory.hpp"
#include "cstr/pid_controller.hpp"
#include "cstr/sliding_mode_controller.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

TEST(SlidingSurface, ValueOnARampError) {
  // e(t) = e0 + a t: de/dt = a exactly, so S = a + c e from the second sample on.
  const double c = 0.7, a = -0.3, e0 = 0.5, dt = 0.01;
  SlidingSurface s(c);
  EXPECT_NEAR(s.update(e0, dt), c * e0, 1e-14);  // first sample: no rate yet
  for (int k = 1; k < 50; ++k) {
    const double e = e0 + a * k * dt;
    EXPECT_NEAR(s.update(e, dt), a + c * e, 1e-10) << "sample " << k;
  }
}

TEST(SlidingSurface, FilteredRateConvergesToTheRamp) {
  const double c = 0.1, a = 2.0, dt = 0.01, n = 50.0;
  SlidingSurface s(c, n);
  s.reset(0.0);
  double e = 0.0;
  double previous_rate = 0.0;
  for (int k = 1; k <= 400; ++k) {
    e = a * k * dt;
    const double rate = s.update(e, dt) - c * e;
    // Backward Euler of N/(s + N) on the raw difference: the estimate rises monotonically to a.
    EXPECT_NEAR(rate, (previous_rate + n * dt * a) / (1.0 + n * dt), 1e-10) << "sample " << k;
    EXPECT_GE(rate, previous_rate - 1e-12);
    EXPECT_LE(rate, a + 1e-9);
    previous_rate = rate;
  }
  EXPECT_NEAR(s.value(), a + c * e, 1e-6);
  EXPECT_LT(n * dt * a / (1.0 + n * dt), 0.7 * a);  // the first sample saw only a third of the rate
}

TEST(SlidingSurface, ResetStartsWithZeroRate) {
  SlidingSurface s(0.4);
  s.reset(2.0);
  EXPECT_DOUBLE_EQ(s.value(), 0.8);
  EXPECT_NEAR(s.update(2.0, 0.1), 0.8, 1e-14);
  EXPECT_THROW(SlidingSurface(0.0), ParameterError);
  EXPECT_THROW(s.setSlope(-1.0), ParameterError);
  EXPECT_THROW((void)s.update(1.0, 0.0), ParameterError);
}

TEST(SwitchingTerm, SignFunction) {
  SlidingModeParameters p;
  p.k = 0.3;
  EXPECT_DOUBLE_EQ(switchingTerm(p, 1e-9), 0.3);
  EXPECT_DOUBLE_EQ(switchingTerm(p, 5.0), 0.3);
  EXPECT_DOUBLE_EQ(switchingTerm(p, -1e-9), -0.3);
  EXPECT_DOUBLE_EQ(switchingTerm(p, 0.0), 0.0);
}

TEST(SwitchingTerm, BoundaryLayerIsLinearInsideAndSaturatesOutside) {
  SlidingModeParameters p;
  p.k = 0.3;
  p.phi = 0.2;
  p.switching = SwitchingFunction::BoundaryLayer;
  EXPECT_NEAR(switchingTerm(p, 0.1), 0.3 * 0.5, 1e-15);
  EXPECT_NEAR(switchingTerm(p, -0.05), -0.3 * 0.25, 1e-15);
  EXPECT_DOUBLE_EQ(switchingTerm(p, 0.2), 0.3);
  EXPECT_DOUBLE_EQ(switchingTerm(p, 7.0), 0.3);
  EXPECT_DOUBLE_EQ(switchingTerm(p, -7.0), -0.3);
  // Inside the layer it is smaller than sign(S); outside the two agree.
  SlidingModeParameters sign = p;
  sign.switching = SwitchingFunction::Sign;
  EXPECT_LT(std::abs(switchingTerm(p, 0.01)), std::abs(switchingTerm(sign, 0.01)));
  EXPECT_DOUBLE_EQ(switchingTerm(p, 0.5), switchingTerm(sign, 0.5));
}

// The paper's hybrid (eq. 25 with eq. 30 as printed): derivative and surface rate on the error,
// b = 1, so that the expectations below can spell out the kick terms of Kd de/dt and dS.
ControllerConfig hybridConfig() {
  ControllerConfig c;
  c.algorithm = Algorithm::Hybrid;
  c.preset = GainPreset::Paper;
  c.derivative_on = DerivativeOn::Error;
  c.setpoint_weight = 1.0;
  c.smc.c = 0.1;
  c.smc.k = 0.1;
  c.limits = InputLimits::unbounded();
  return c;
}

PidController twinPid(const ControllerConfig& c) {
  PidParameters p;
  p.gains = resolveGains(c);
  p.limits = c.limits;
  p.anti_windup = c.anti_windup;
  return PidController(p, "twin");
}

TEST(HybridController, IsPidPlusSwitchingTerm) {
  const ControllerConfig cfg = hybridConfig();
  auto hybrid = makeController(cfg);
  ASSERT_EQ(hybrid->algorithm(), "hybrid");
  auto* smc = dynamic_cast<SlidingModeController*>(hybrid.get());
  ASSERT_NE(smc, nullptr);
  PidController pid = twinPid(cfg);
  SlidingSurface surface(cfg.smc.c);
  const double dt = 0.01, r = 1.0;
  hybrid->activate(0.0, 0.0, 0.0);
  pid.activate(0.0, 0.0, 0.0);
  surface.reset(0.0);
  int positive = 0, negative = 0;
  for (int k = 0; k < 300; ++k) {
    // An oscillating measurement, so that S changes sign.
    const double y = 1.0 - std::exp(-0.01 * k) * std::cos(0.1 * k);
    const double s = surface.update(r - y, dt);
    const double expected = pid.update(r, y, dt) + (s > 0 ? cfg.smc.k : (s < 0 ? -cfg.smc.k : 0.0));
    ASSERT_NEAR(hybrid->update(r, y, dt), expected, 1e-12) << "sample " << k;
    EXPECT_NEAR(smc->surface(), s, 1e-12);
    EXPECT_DOUBLE_EQ(std::abs(smc->lastSwitchingTerm()), cfg.smc.k);
    (s > 0 ? positive : negative) += 1;
  }
  EXPECT_GT(positive, 10);
  EXPECT_GT(negative, 10);
}

TEST(HybridController, WithZeroSwitchingGainIsThePid) {
  ControllerConfig cfg = hybridConfig();
  cfg.smc.k = 0.0;
  cfg.limits = {0.0, 5.0};
  auto hybrid = makeController(cfg);
  PidController pid = twinPid(cfg);
  for (int k = 0; k < 100; ++k) {
    const double y = 0.02 * k;
    EXPECT_DOUBLE_EQ(hybrid->update(1.0, y, 0.01), pid.update(1.0, y, 0.01));
  }
}

int hybridSamplesToLeaveSaturation(AntiWindup aw) {
  // Saturated for 10 min with e = +1, then e = -0.2 (no derivative, so no kick hides the windup).
  ControllerConfig cfg = hybridConfig();
  cfg.gains = PidGains{1.0, 1.0, 0.0};
  cfg.limits = {0.0, 1.0};
  cfg.anti_windup = aw;
  auto hybrid = makeController(cfg);
  for (int k = 0; k < 1000; ++k) EXPECT_DOUBLE_EQ(hybrid->update(1.0, 0.0, 0.01), 1.0);
  for (int k = 1; k <= 100000; ++k)
    if (hybrid->update(0.0, 0.2, 0.01) < 1.0 - 1e-9) return k;
  return -1;
}

TEST(HybridController, AntiWindupSeesTheTotalInput) {
  const int clamp = hybridSamplesToLeaveSaturation(AntiWindup::Clamping);
  const int none = hybridSamplesToLeaveSaturation(AntiWindup::None);
  EXPECT_GE(clamp, 1);
  EXPECT_LE(clamp, 2);
  // Without anti-windup: integral 10, unwound at 0.002 per sample until 1 - 0.2 - (-0.1) > u.
  EXPECT_NEAR(none, (10.0 - 0.2 - 0.1 - 1.0) / 0.002, 3.0);
}

TEST(HybridController, ActivateAtZeroErrorIsBumpless) {
  auto hybrid = makeController(hybridConfig());
  const double ki = resolveGains(hybridConfig()).ki;
  for (int k = 0; k < 20; ++k) (void)hybrid->update(2.0, 0.05 * k, 0.01);
  hybrid->activate(0.57, 1.1, 1.1);
  EXPECT_NEAR(hybrid->update(1.1, 1.1, 0.01), 0.57, 1e-12);
  EXPECT_NEAR(hybrid->update(1.1, 1.1, 0.01), 0.57, 1e-12);
  // Then the law's own step: Ki e dt plus the derivative kick of a 0.01 setpoint change, plus K.
  EXPECT_NEAR(hybrid->update(1.11, 1.1, 0.01), 0.57 + 1.7258 * 0.01 + ki * 0.01 * 0.01 + 0.3654 + 0.1, 1e-9);
}

TEST(HybridController, ActivateWithErrorIsBumpless) {
  auto hybrid = makeController(hybridConfig());
  const double ki = resolveGains(hybridConfig()).ki;
  for (int k = 0; k < 20; ++k) (void)hybrid->update(2.0, 0.05 * k, 0.01);
  const double u0 = 0.57, r = 1.2, y = 1.1;
  hybrid->activate(u0, r, y);
  EXPECT_NEAR(hybrid->update(r, y, 0.01), u0 + ki * (r - y) * 0.01, 1e-12);
}

TEST(HybridController, TrackThenUpdateIsWithinOneNormalStep) {
  const ControllerConfig cfg = hybridConfig();
  auto hybrid = makeController(cfg);
  const double ki = resolveGains(cfg).ki, dt = 0.01, r = 1.2;
  double u_applied = 0.0, y = 1.0;
  for (int k = 0; k < 500; ++k) {
    u_applied = 0.6 + 0.3 * std::sin(0.05 * k);
    y = 1.0 + 0.1 * std::sin(0.02 * k);
    hybrid->track(u_applied, r, y, dt);
  }
  for (int k = 0; k < 3; ++k) hybrid->track(u_applied, r, y, dt);
  // S = c e keeps its sign, so the switching term is the one already inside u_applied.
  EXPECT_NEAR(hybrid->update(r, y, dt), u_applied + ki * (r - y) * dt, 1e-12);
}

TEST(HybridController, AlignContinuesFromTheAppliedInput) {
  const ControllerConfig cfg = hybridConfig();
  auto hybrid = makeController(cfg);
  const double ki = resolveGains(cfg).ki, dt = 0.01, r = 1.2, y = 1.1;
  for (int k = 0; k < 5; ++k) (void)hybrid->update(r, y, dt);
  hybrid->align(0.4);
  // S = c e > 0 throughout, so K sgn(S) is already inside the applied input.
  EXPECT_NEAR(hybrid->update(r, y, dt), 0.4 + ki * (r - y) * dt, 1e-12);
}

TEST(HybridController, ParametersListTheSurfaceAndSwitching) {
  ControllerConfig cfg = hybridConfig();
  cfg.smc.c = 0.25;
  cfg.smc.k = 0.15;
  cfg.smc.phi = 0.05;
  auto hybrid = makeController(cfg);
  const auto ps = hybrid->parameters();
  auto find = [&](const std::string& key) {
    for (const auto& [name, value] : ps)
      if (name == key) return value;
    ADD_FAILURE() << "parameter " << key << " missing";
    return std::nan("");
  };
  EXPECT_DOUBLE_EQ(find("c"), 0.25);
  EXPECT_DOUBLE_EQ(find("k"), 0.15);
  EXPECT_DOUBLE_EQ(find("phi"), 0.05);
  EXPECT_DOUBLE_EQ(find("kp"), 1.7258);  // the paper's section-3 IMC gains
  EXPECT_DOUBLE_EQ(find("ki"), 2.00035);
  EXPECT_DOUBLE_EQ(find("kd"), 0.3654);
}

TEST(HybridController, SetParameterRoutesAndRefuses) {
  auto hybrid = makeController(hybridConfig());
  hybrid->setParameter("k", 0.4);
  hybrid->setParameter("kp", 2.0);
  hybrid->activate(0.0, 0.0, 0.0);
  // Positive error ramp: S > 0, U = Kp e + Ki e dt + 0.4.
  EXPECT_NEAR(hybrid->update(0.5, 0.0, 0.01), 2.0 * 0.5 + 2.00035 * 0.5 * 0.01 + 0.3654 * 0.5 / 0.01 + 0.4, 1e-9);
  const auto before = hybrid->parameters();
  EXPECT_THROW(hybrid->setParameter("c", 0.0), ParameterError);
  EXPECT_THROW(hybrid->setParameter("k", -1.0), ParameterError);
  EXPECT_THROW(hybrid->setParameter("kd", -1.0), ParameterError);
  try {
    hybrid->setParameter("gamma", 1.0);
    FAIL() << "unknown key accepted";
  } catch (const ParameterError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("gamma"), std::string::npos) << msg;
    EXPECT_NE(msg.find("c, k, phi"), std::string::npos) << msg;
  }
  EXPECT_EQ(hybrid->parameters(), before);
}

TEST(SmcController, EquivalentControlIsAPiOnTheSurface) {
  // Stand-alone SMC: U_C = ks (e + c int e), ks = 1/Kp of the model by default.
  ControllerConfig cfg;
  cfg.algorithm = Algorithm::Smc;
  cfg.smc.c = 0.2;
  const PidGains g = resolveGains(cfg);
  const OperatingPoint op = operatingPoint(cfg.model, cfg.model.d_s, cfg.model.caf_s);
  const double kp_model = transferFunction(linearize(cfg.model, op), 0).dcGain();
  EXPECT_NEAR(g.kp, 1.0 / kp_model, 1e-12);
  EXPECT_NEAR(g.ki, 0.2 / kp_model, 1e-12);
  EXPECT_DOUBLE_EQ(g.kd, 0.0);
  cfg.ks = 3.0;
  EXPECT_DOUBLE_EQ(resolveGains(cfg).kp, 3.0);
  EXPECT_EQ(makeController(cfg)->algorithm(), "smc");
}

TEST(Factory, ParseAlgorithmRoundTripsAndRefusesUnknownNames) {
  for (const Algorithm a : {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Smc, Algorithm::Hybrid})
    EXPECT_EQ(parseAlgorithm(toString(a)), a);
  try {
    (void)parseAlgorithm("fuzzy");
    FAIL() << "unknown algorithm accepted";
  } catch (const ParameterError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'fuzzy'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("pid, imc-pid, smc, hybrid"), std::string::npos) << msg;
  }
  EXPECT_THROW((void)parseAlgorithm("PID"), ParameterError);  // names are case-sensitive
}

TEST(Factory, BuildsEachAlgorithmWithItsGains) {
  ControllerConfig c;
  c.algorithm = Algorithm::Pid;
  auto pid = makeController(c);
  EXPECT_EQ(pid->algorithm(), "pid");
  EXPECT_NE(dynamic_cast<PidController*>(pid.get()), nullptr);
  const auto& g = dynamic_cast<PidController&>(*pid).pidParameters().gains;
  EXPECT_DOUBLE_EQ(g.kp, 0.20);  // the paper's "Ziegler-Nichols" gains
  EXPECT_DOUBLE_EQ(g.ki, 0.95);
  EXPECT_DOUBLE_EQ(g.kd, 0.23);
  c.algorithm = Algorithm::ImcPid;
  c.preset = GainPreset::Derived;
  const auto imc = dynamic_cast<PidController&>(*makeController(c)).pidParameters().gains;
  EXPECT_NEAR(imc.kp, ImcPidTuning::derivedFromModel(c.model, 0.5).kp, 1e-15);
}

TEST(ControllerConfig, SetParsesKeys) {
  ControllerConfig c;
  c.algorithm = Algorithm::ImcPid;
  c.set("preset", "paper");
  EXPECT_EQ(c.preset, GainPreset::Paper);
  c.set("kp", "2.5");
  ASSERT_TRUE(c.gains.has_value());
  EXPECT_DOUBLE_EQ(c.gains->kp, 2.5);
  EXPECT_DOUBLE_EQ(c.gains->ki, 2.00035);  // the rest is filled from the preset in force
  c.set("lambda", "0.8");
  EXPECT_DOUBLE_EQ(c.lambda, 0.8);
  EXPECT_FALSE(c.gains.has_value());  // a new lambda re-derives the gains
  c.set("c", "0.3");
  c.set("k", "0.05");
  c.set("phi", "0.02");
  c.set("switching", "sat");
  c.set("n", "10");
  c.set("derivative_on", "measurement");
  c.set("anti_windup", "back-calculation");
  c.set("u_max", "3.5");
  c.set("u_min", "-1e-1");
  EXPECT_DOUBLE_EQ(c.smc.c, 0.3);
  EXPECT_DOUBLE_EQ(c.smc.k, 0.05);
  EXPECT_DOUBLE_EQ(c.smc.phi, 0.02);
  EXPECT_EQ(c.smc.switching, SwitchingFunction::BoundaryLayer);
  EXPECT_DOUBLE_EQ(c.derivative_filter_n, 10.0);
  EXPECT_EQ(c.derivative_on, DerivativeOn::Measurement);
  EXPECT_EQ(c.anti_windup, AntiWindup::BackCalculation);
  EXPECT_DOUBLE_EQ(c.limits.u_max, 3.5);
  EXPECT_DOUBLE_EQ(c.limits.u_min, -0.1);
  EXPECT_NO_THROW(c.validate());
}

TEST(ControllerConfig, SetRefusesBadKeysAndValues) {
  ControllerConfig c;
  const ControllerConfig untouched = c;
  const auto expect_refused = [&](const char* key, const char* value, const char* must_name) {
    try {
      c.set(key, value);
      ADD_FAILURE() << key << " = " << value << " accepted";
    } catch (const ParameterError& e) {
      EXPECT_NE(std::string(e.what()).find(must_name), std::string::npos) << e.what();
    }
  };
  expect_refused("gain", "1", "gain");
  expect_refused("kp", "abc", "abc");
  expect_refused("kp", "1.5x", "1.5x");
  expect_refused("kp", "", "kp");
  expect_refused("ki", "inf", "ki");
  expect_refused("preset", "fast", "paper, derived");
  expect_refused("switching", "tanh", "sign, sat");
  expect_refused("anti_windup", "off", "clamping");
  expect_refused("derivative_on", "setpoint", "measurement");
  EXPECT_EQ(c.lambda, untouched.lambda);
  EXPECT_EQ(c.preset, untouched.preset);
  EXPECT_EQ(c.anti_windup, untouched.anti_windup);
  // Parsed but out of range: refused when the controller is built.
  c.set("lambda", "-1");
  EXPECT_THROW(c.validate(), ParameterError);
  EXPECT_THROW((void)makeController(c), ParameterError);
}

}  // namespace
}  // namespace cstr
