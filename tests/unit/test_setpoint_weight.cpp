// No derivative kick by default: derivative (and the sliding surface's de/dt) on the measurement,
// and setpoint weighting Kp (b r - y) with b from the model, so that a setpoint step moves D in
// its first sample by no more than the steady-state change of D the step needs.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <string>
#include <vector>

#include "cstr/cascade_sliding_mode_controller.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/pid_controller.hpp"
#include "cstr/plant.hpp"
#include "cstr/sliding_surface.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

struct Shipped {
  std::string name;
  ControllerConfig config;
};

std::vector<Shipped> shippedControllers() {
  std::vector<Shipped> out;
  for (const Algorithm a :
       {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Smc, Algorithm::Hybrid, Algorithm::CascadeSmc}) {
    ControllerConfig c;
    c.algorithm = a;
    out.push_back({std::string(toString(a)), c});
  }
  ControllerConfig sat;
  sat.algorithm = Algorithm::Hybrid;
  sat.set("switching", "sat");
  sat.set("phi", "0.5");
  out.push_back({"hybrid switching=sat phi=0.5", sat});
  return out;
}

double lowBranchInput(double cb) { return inputsForSetpoint(VanDeVusseParams{}, 10.0, cb).at(0); }

struct Step {
  double from;
  double to;
};
// From C_B = 1.0 and 1.2, +-0.1; 1.2 + 0.1 = 1.3 is beyond the top of C_B(D) (1.266 mol/L, no
// steady state), so the upward step from 1.2 is +0.05.
const std::vector<Step> kSteps{{1.0, 1.1}, {1.0, 0.9}, {1.2, 1.1}, {1.2, 1.25}};

TEST(SetpointKick, DefaultConfigIsMeasurementDerivativeWithAModelWeight) {
  const ControllerConfig c;
  EXPECT_FALSE(c.derivative_on.has_value());
  EXPECT_EQ(resolveDerivativeOn(c), DerivativeOn::Measurement);
  EXPECT_FALSE(c.setpoint_weight.has_value());
  // Per algorithm (derivation in controller_factory.hpp): b = (1/K_max - switching) / G0.
  auto b = [](const std::string& key, const std::string& value, Algorithm a) {
    ControllerConfig x;
    x.algorithm = a;
    if (!key.empty()) x.set(key, value);
    return resolveSetpointWeight(x);
  };
  EXPECT_DOUBLE_EQ(b("", "", Algorithm::Pid), 1.0);  // ZN Kp = 0.2 kicks by less than needed already
  EXPECT_NEAR(b("", "", Algorithm::ImcPid), 0.4402, 1e-3);
  EXPECT_DOUBLE_EQ(b("", "", Algorithm::Smc), 0.0);     // sign switching: K is the whole budget
  EXPECT_DOUBLE_EQ(b("", "", Algorithm::Hybrid), 0.0);  // idem
  ControllerConfig sat;
  sat.algorithm = Algorithm::Hybrid;
  sat.set("switching", "sat");
  sat.set("phi", "0.5");
  EXPECT_NEAR(resolveSetpointWeight(sat), 0.4286, 1e-3);
  EXPECT_NEAR(b("", "", Algorithm::CascadeSmc), 0.1022, 1e-3);
  EXPECT_DOUBLE_EQ(b("setpoint_weight", "0.7", Algorithm::ImcPid), 0.7);  // explicit overrides auto
}

TEST(SetpointKick, FirstSampleMovesDAtMostTheSteadyStateChange) {
  // Sign switching moves D by K = 0.1 when S leaves 0, by 2K when S had the other sign: from the
  // steady state at 1.2 (e = +1e-16, U_D = +K) the step to 1.1 moves D by -0.2002 (0.92 of the
  // 0.2175 needed); a step down from a state with U_D = +K at C_B = 1.0 would move it by 0.2, more
  // than the 0.089 the step needs. No setpoint weight removes that: it is the discontinuity of sgn.
  const VanDeVusseParams m;
  for (const auto& [name, cfg] : shippedControllers()) {
    for (const Step& s : kSteps) {
      ControllerConfig c = cfg;
      c.limits = {0.0, 5.0};
      auto ctl = makeController(c);
      const double d0 = lowBranchInput(s.from), d1 = lowBranchInput(s.to);
      const ReactorState x0 = steadyState(m, d0, m.caf_s);
      ctl->activate(d0, s.from, {x0.cb, x0.ca});
      const double u = ctl->update(s.to, {x0.cb, x0.ca}, 0.01);
      EXPECT_LE(std::abs(u - d0), 1.2 * std::abs(d1 - d0))
          << name << ": " << s.from << " -> " << s.to << ", dD = " << u - d0 << ", dD_ss = " << d1 - d0;
      // And it moves the right way (or not at all, which only the integrator then undoes).
      EXPECT_GE((u - d0) * (d1 - d0), 0.0) << name << ": " << s.from << " -> " << s.to;
    }
  }
}

TEST(SetpointKick, EveryShippedControllerStillReachesTheNewSetpoint) {
  // Closed loop on the nonlinear reactor (CVODE), ZOH at dt = 0.01 min, as runClosedLoop does.
  // Stated time: from 12 min after the step on (80 min for smc: its U_C is a PI with integral
  // time 1/c = 10 min whose slow closed-loop pole, about 1/20 1/min, b = 1 cancelled with its
  // zero; b = 0 exposes it to the setpoint, the price of no kick with sign switching), C_B stays
  // within 0.01 mol/L (10 % of the step) of the new setpoint, for 3 min. Sign switching (smc,
  // hybrid) chatters by design (K sgn(S), paper eq. 29): for those the mean over that window is
  // within 0.01 mol/L and the ripple within 0.08.
  const VanDeVusseParams m;
  const double dt = 0.01;
  for (const auto& [name, cfg] : shippedControllers()) {
    const bool chatters = (cfg.algorithm == Algorithm::Smc || cfg.algorithm == Algorithm::Hybrid) &&
                          cfg.smc.switching == SwitchingFunction::Sign;
    for (const Step& s : kSteps) {
      ControllerConfig c = cfg;
      c.limits = {0.0, 5.0};
      auto ctl = makeController(c);
      const double d0 = lowBranchInput(s.from);
      NonlinearReactorPlant plant(m, steadyState(m, d0, m.caf_s));
      ctl->activate(d0, s.from, {plant.state().cb, plant.state().ca});
      double worst_late = 0.0, sum_late = 0.0;
      int n_late = 0;
      const int settle = cfg.algorithm == Algorithm::Smc ? 8000 : 1200;
      for (int k = 0; k < settle + 300; ++k) {
        const double u = ctl->update(s.to, {plant.state().cb, plant.state().ca}, dt);
        plant.step(u, m.caf_s, dt);
        if (k >= settle) {
          worst_late = std::max(worst_late, std::abs(plant.output() - s.to));
          sum_late += plant.output() - s.to;
          ++n_late;
        }
      }
      const double mean_late = sum_late / n_late;
      if (chatters) {
        EXPECT_LT(std::abs(mean_late), 0.01) << name << ": " << s.from << " -> " << s.to;
        EXPECT_LT(worst_late, 0.08) << name << ": " << s.from << " -> " << s.to;
      } else {
        EXPECT_LT(worst_late, 0.01) << name << ": " << s.from << " -> " << s.to;
      }
    }
  }
}

TEST(SetpointKick, PaperFormStillKicks) {
  // The paper's form (derivative on the error, b = 1), as the paper study uses it: the D kick of
  // Kd de/dt is back, Kd dr / dt = 0.23 * 0.1 / 0.01 = 2.3 1/min on top of Kp dr.
  ControllerConfig c;
  c.algorithm = Algorithm::Pid;
  c.set("derivative_on", "error");
  c.set("setpoint_weight", "1");
  auto ctl = makeController(c);
  ctl->activate(0.5, 1.0, 1.0);
  EXPECT_NEAR(ctl->update(1.1, 1.0, 0.01) - 0.5, 0.20 * 0.1 + 0.95 * 0.1 * 0.01 + 0.23 * 0.1 / 0.01, 1e-12);
}

TEST(SetpointKick, SurfaceOnTheMeasurementMovesByCTimesTheStep) {
  // S = -dy/dt + c e: a setpoint step dr moves S by c dr; on the error it moves by dr / dt too.
  const double c = 0.1, dt = 0.01;
  SlidingSurface meas(c, 0.0, DerivativeOn::Measurement);
  SlidingSurface err(c, 0.0, DerivativeOn::Error);
  meas.reset(0.0, 1.0);
  err.reset(0.0, 1.0);
  EXPECT_NEAR(meas.update(0.1, dt, 1.0), c * 0.1, 1e-15);
  EXPECT_NEAR(err.update(0.1, dt, 1.0), 0.1 / dt + c * 0.1, 1e-12);
  // At a constant setpoint the two agree: de/dt = -dy/dt.
  EXPECT_NEAR(meas.update(0.08, dt, 1.02), err.update(0.08, dt, 1.02), 1e-12);
}

TEST(SetpointWeight, ProportionalActsOnWeightedSetpointIntegralOnFullError) {
  PidParameters p;
  p.gains = {2.0, 0.5, 0.0};
  p.limits = InputLimits::unbounded();
  p.setpoint_weight = 0.25;
  PidController pid(p);
  const double dt = 0.1;
  // u = Kp (b r - y) + Ki dt (r - y): 2 (0.25 - 0.2) + 0.5 * 0.1 * 0.8
  EXPECT_NEAR(pid.update(1.0, 0.2, dt), 2.0 * (0.25 * 1.0 - 0.2) + 0.5 * dt * 0.8, 1e-12);
  EXPECT_NEAR(pid.integral(), 0.5 * dt * 0.8, 1e-12);
}

TEST(SetpointWeight, LiveChangeIsBumplessAndReported) {
  PidParameters p;
  p.gains = {2.0, 0.5, 0.1};
  p.limits = InputLimits::unbounded();
  p.derivative_on = DerivativeOn::Measurement;
  PidController pid(p);
  pid.activate(0.6, 1.0, 0.9);
  const double u0 = pid.update(1.0, 0.9, 0.01);
  pid.setParameter("setpoint_weight", 0.3);
  // Same sample again: only Ki dt e is added, the change of b went into the integrator.
  EXPECT_NEAR(pid.update(1.0, 0.9, 0.01), u0 + 0.5 * 0.01 * 0.1, 1e-12);
  bool found = false;
  for (const auto& [k, v] : pid.parameters())
    if (k == "setpoint_weight") found = (v == 0.3);
  EXPECT_TRUE(found);
  EXPECT_THROW(pid.setParameter("setpoint_weight", 1.5), ParameterError);
  EXPECT_THROW(pid.setParameter("setpoint_weight", -0.1), ParameterError);
}

TEST(SetpointWeight, ConfigKeyIsANumberInZeroOne) {
  EXPECT_FALSE(takesChoice("setpoint_weight"));
  ControllerConfig c;
  c.set("setpoint_weight", "0.5");
  EXPECT_DOUBLE_EQ(*c.setpoint_weight, 0.5);
  try {
    c.set("setpoint_weight", "1.5");
    FAIL() << "b = 1.5 accepted";
  } catch (const ParameterError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("setpoint_weight = 1.5"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[0, 1]"), std::string::npos) << msg;
  }
  // The hybrid and the cascade take it live too.
  for (const Algorithm a : {Algorithm::Hybrid, Algorithm::CascadeSmc}) {
    ControllerConfig x;
    x.algorithm = a;
    auto ctl = makeController(x);
    ctl->setParameter("setpoint_weight", 0.8);
    bool found = false;
    for (const auto& [k, v] : ctl->parameters())
      if (k == "setpoint_weight") found = (v == 0.8);
    EXPECT_TRUE(found) << toString(a);
  }
}

TEST(SetpointWeight, CascadeOuterLoopWeightsTheReferenceAndRetunesBumplessly) {
  CascadeSmcParameters p;
  p.outer = cascadeOuterGains(VanDeVusseParams{}, 0.5);
  p.limits = {0.0, 5.0};
  p.setpoint_weight = 0.5;
  CascadeSlidingModeController ctl(p);
  const VanDeVusseParams m;
  const ReactorState xs = steadyState(m, m.d_s, m.caf_s);
  ctl.activate(m.d_s, xs.cb, {xs.cb, xs.ca});
  const double ref0 = ctl.caReference();
  (void)ctl.update(xs.cb + 0.1, {xs.cb, xs.ca}, 0.01);
  // C_A* = Kc (b r - y) + I: the step raises it by Kc b dr + Ki dt dr.
  EXPECT_NEAR(ctl.caReference() - ref0, p.outer.kp * 0.5 * 0.1 + p.outer.ki * 0.01 * 0.1, 1e-12);
  const double ref1 = ctl.caReference();
  ctl.setParameter("setpoint_weight", 1.0);
  EXPECT_NEAR(ctl.caReference(), ref1, 1e-12);  // bumpless: C_A* (and so D) unchanged
}

}  // namespace
}  // namespace cstr
