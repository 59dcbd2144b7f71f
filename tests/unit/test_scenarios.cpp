// The named closed-loop studies: the paper's Table 1 PID row, the ISE bound that a RHP zero puts
// on every controller, reachability of setpoints and what integral action does beyond it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <string>

#include "cstr/scenario.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

ControllerConfig config(Algorithm a, GainPreset preset = GainPreset::Paper) {
  ControllerConfig c;
  c.algorithm = a;
  c.preset = preset;
  return c;
}

ScenarioResult run(const std::string& name, const ControllerConfig& c, const ScenarioOptions& o = {}) {
  return runScenario(makeScenario(name, o), o, c, std::string(toString(c.algorithm)));
}

TEST(Scenario, NamesAndDefinitions) {
  const auto names = scenarioNames();
  ASSERT_EQ(names.size(), 6U);
  EXPECT_EQ(names.front(), "paper");
  const ScenarioDefinition down = makeScenario("disturbance-down", {});
  EXPECT_DOUBLE_EQ(down.spec.caf.before, 10.0);
  EXPECT_DOUBLE_EQ(down.spec.caf.after, 9.0);
  EXPECT_TRUE(down.regulatory);
  const ScenarioDefinition paper = makeScenario("paper", {});
  EXPECT_EQ(paper.plant, PlantKind::Linear);
  EXPECT_DOUBLE_EQ(paper.spec.setpoint.before, 0.0);
  EXPECT_DOUBLE_EQ(paper.spec.setpoint.after, 1.0);
  EXPECT_TRUE(std::isinf(paper.limits.u_max));  // the paper's Simulink study has no saturation
  ScenarioOptions phys;
  phys.physical_limits = true;
  const ScenarioDefinition limited = makeScenario("paper", phys);
  EXPECT_NEAR(limited.limits.u_min, -4.0 / 7.0, 1e-15);  // D = D_s + u >= 0
  EXPECT_NEAR(limited.limits.u_max, 5.0 - 4.0 / 7.0, 1e-15);
  const ScenarioDefinition up = makeScenario("step-up", {});
  EXPECT_EQ(up.plant, PlantKind::Nonlinear);
  EXPECT_NEAR(up.spec.setpoint.before, 52.5 / 47.0, 1e-12);
  EXPECT_DOUBLE_EQ(up.spec.setpoint.after, 1.2);
  EXPECT_NEAR(up.spec.u_initial, 4.0 / 7.0, 1e-15);
  EXPECT_TRUE(makeScenario("disturbance", {}).regulatory);
}

TEST(Scenario, PaperPidReproducesTable1) {
  const ScenarioResult r = run("paper", config(Algorithm::Pid));
  ASSERT_EQ(r.trajectory.size(), 2001U);  // 20 min at 0.01 min, both ends
  const StepMetrics& m = r.metrics;
  // Paper Table 1, PID row: rise 2.92 min, overshoot 7.43 %, ISE 1.465. Ours: 2.915, 7.424, 1.443.
  EXPECT_NEAR(m.rise_time, 2.92, 0.02 * 2.92);
  EXPECT_NEAR(m.overshoot_pct, 7.43, 0.02 * 7.43);
  EXPECT_NEAR(m.ise, 1.465, 0.03 * 1.465);
  // Tighter: pin our own values so a regression in the loop shows up.
  EXPECT_NEAR(m.rise_time, 2.915, 2e-3);
  EXPECT_NEAR(m.overshoot_pct, 7.424, 2e-3);
  EXPECT_NEAR(m.ise, 1.443, 1e-3);
  EXPECT_NEAR(r.trajectory.back().y, 1.0, 1e-3);
  // The RHP zero: the first move of C_B is against the step.
  EXPECT_GT(m.undershoot_pct, 1.0);
}

TEST(Scenario, NoControllerBeatsTheRhpZeroIseBound) {
  // For a plant with one RHP zero at z = 1/beta, min ISE of a unit step over all causal stabilising
  // controllers is 2/z = 2 beta (Morari & Zafiriou, ch. 4): beta = 0.35493, bound 0.70986.
  const VanDeVusseParams p;
  const double beta = normalise(transferFunction(linearize(p, operatingPoint(p, p.d_s, p.caf_s)), 0)).beta;
  const double bound = 2.0 * beta;
  EXPECT_NEAR(bound, 0.7098, 1e-4);
  for (const Algorithm a : {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Hybrid, Algorithm::Smc}) {
    for (const GainPreset preset : {GainPreset::Paper, GainPreset::Derived}) {
      const ScenarioResult r = run("paper", config(a, preset));
      EXPECT_GE(r.metrics.ise, bound) << toString(a) << (preset == GainPreset::Paper ? " paper" : " derived");
    }
  }
  // Over a sweep of the IMC filter, the best ISE (at lambda ~ 0.3) comes within 3 % of the bound:
  // the bound is tight, and still nobody crosses it.
  double best = 1e9;
  for (const double lambda : {0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0}) {
    ControllerConfig c = config(Algorithm::ImcPid, GainPreset::Derived);
    c.lambda = lambda;
    const double ise = run("paper", c).metrics.ise;
    EXPECT_GE(ise, bound) << "lambda = " << lambda;
    best = std::min(best, ise);
  }
  EXPECT_LT(best, 1.03 * bound);
}

TEST(Scenario, ImcPidTracksANonlinearSetpointStep) {
  const ScenarioResult r = run("step-up", config(Algorithm::ImcPid, GainPreset::Derived));
  EXPECT_NEAR(r.trajectory.back().y, 1.2, 1e-3);
  // At the end the input holds the left-branch steady state for C_B = 1.2.
  EXPECT_NEAR(r.trajectory.back().u, inputsForSetpoint(VanDeVusseParams{}, 10.0, 1.2).front(), 1e-3);
  EXPECT_LT(r.metrics.overshoot_pct, 1.0);
  EXPECT_LT(r.metrics.settling_time, 10.0);
}

TEST(Scenario, SignSwitchingChattersWhereTheBoundaryLayerDoesNot) {
  // K sgn(S) switches every sample once S is near zero: its input total variation dwarfs the
  // IMC-PID's on the same step. A boundary layer removes most of it.
  const double tv_pid = run("step-up", config(Algorithm::ImcPid)).metrics.u_total_variation;
  const double tv_sign = run("step-up", config(Algorithm::Hybrid)).metrics.u_total_variation;
  ControllerConfig sat = config(Algorithm::Hybrid);
  sat.smc.switching = SwitchingFunction::BoundaryLayer;
  sat.smc.phi = 0.5;
  const double tv_sat = run("step-up", sat).metrics.u_total_variation;
  EXPECT_GT(tv_sign, 5.0 * tv_pid);
  EXPECT_LT(tv_sat, 0.5 * tv_sign);
}

TEST(Scenario, CommandDelayShiftsTheInputAndThePidStillSettles) {
  // The network's dead time between controller and plant (cstr-sim --delay-samples): each
  // answer reaches the plant d samples late, u_initial in force until the first one arrives.
  ScenarioOptions o;
  o.setpoint = 1.15;
  const ScenarioResult direct = run("step-up", config(Algorithm::Pid, GainPreset::Derived), o);
  o.delay_samples = 3;
  const ScenarioResult late = run("step-up", config(Algorithm::Pid, GainPreset::Derived), o);
  ASSERT_EQ(late.trajectory.size(), direct.trajectory.size());
  // The setpoint steps at t = 1 min (k = 100): the direct loop answers at once, the late loop's
  // first answer to it, computed from the same C_B, is applied three samples later.
  ASSERT_GT(std::abs(direct.trajectory[100].u - 4.0 / 7.0), 1e-3);
  for (std::size_t k = 100; k < 103; ++k) EXPECT_DOUBLE_EQ(late.trajectory[k].u, 4.0 / 7.0) << k;
  EXPECT_NEAR(late.trajectory[103].u, direct.trajectory[100].u, 1e-12);
  // 0.03 min of dead time against a 3 min rise: the same settled loop, no chatter. The input
  // moves about 2.1 1/min in all (the kick at the step included, which the delay moves into the
  // metrics' window: docs/metrics.md); chattering moves it by hundreds.
  EXPECT_NEAR(late.trajectory.back().y, 1.15, 1e-3);
  EXPECT_LT(late.metrics.u_total_variation, 3.0);
  EXPECT_NEAR(late.metrics.ise, direct.metrics.ise, 0.05 * direct.metrics.ise);
}

TEST(Scenario, ReAligningOnItsOwnDelayedAnswerMakesThePidChatter) {
  // Why the controller service tracks the applied input only when it is not its own: with the
  // answers 2 samples late, re-basing the integrator every sample on the input the plant applies
  // (our answer of 2 samples ago) feeds the delay back into the integral.
  ScenarioOptions o;
  o.setpoint = 1.15;
  const ScenarioDefinition s = makeScenario("step-up", o);
  auto total_variation = [&](bool realign) {
    ControllerConfig c = config(Algorithm::Pid, GainPreset::Derived);
    c.model = o.model;
    c.limits = s.limits;
    auto controller = makeController(c);
    auto plant = makePlant(s, o);
    controller->activate(s.spec.u_initial, s.spec.setpoint.before, plant->output());
    std::deque<double> in_flight(2, s.spec.u_initial);
    double u = s.spec.u_initial, tv = 0.0;
    for (int k = 0; k < 1500; ++k) {
      if (realign) controller->align(u);
      const double t = static_cast<double>(k) * s.spec.dt;
      in_flight.push_back(controller->update(s.spec.setpoint.at(t), plant->output(), s.spec.dt));
      tv += std::abs(in_flight.front() - u);
      u = in_flight.front();
      in_flight.pop_front();
      plant->step(u, o.model.caf_s, s.spec.dt);
    }
    return tv;
  };
  const double own = total_variation(false);
  const double realigned = total_variation(true);
  EXPECT_LT(own, 3.0);                // the setpoint transient: about 2 1/min
  EXPECT_GT(realigned, 100.0 * own);  // measured: 1,934 against 2.1 1/min
}

TEST(Scenario, DisturbanceIsRejected) {
  const ScenarioResult r = run("disturbance", config(Algorithm::ImcPid, GainPreset::Derived));
  EXPECT_NEAR(r.trajectory.back().y, 52.5 / 47.0, 1e-4);
  EXPECT_TRUE(std::isnan(r.metrics.rise_time));
  EXPECT_GT(r.metrics.overshoot_pct, 1.0);   // the feed step is felt...
  EXPECT_LT(r.metrics.overshoot_pct, 10.0);  // ...and held within 10 % of C_B
  // More feed needs less dilution for the same C_B: the left root at C_Af = 11.
  EXPECT_NEAR(r.trajectory.back().u, inputsForSetpoint(VanDeVusseParams{}, 11.0, 52.5 / 47.0).front(), 1e-3);
}

TEST(Scenario, UnknownNameIsRefused) {
  try {
    (void)makeScenario("ramp", {});
    FAIL() << "unknown scenario accepted";
  } catch (const ParameterError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'ramp'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("paper, step-up, step-down, unreachable, disturbance"), std::string::npos) << msg;
  }
}

TEST(Scenario, UnreachableSetpointIsRefused) {
  const auto expect_unreachable = [](const std::string& name, const ScenarioOptions& o) {
    try {
      (void)makeScenario(name, o);
      ADD_FAILURE() << name << ": unreachable setpoint accepted";
    } catch (const ParameterError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("unreachable"), std::string::npos) << msg;
      EXPECT_NE(msg.find("1.266"), std::string::npos) << msg;  // the top of the reachable set
      EXPECT_NE(msg.find("1.3"), std::string::npos) << msg;
    }
  };
  expect_unreachable("unreachable", {});
  ScenarioOptions o;
  o.setpoint = 1.3;
  expect_unreachable("step-up", o);
  o.setpoint = 1.25;
  EXPECT_NO_THROW((void)makeScenario("step-up", o));
}

TEST(Scenario, IntegralActionBeyondThePeakDrivesDToTheLimit) {
  // C_B = 1.3 has no steady state: the integrator keeps raising D, past the peak at D = 1.292
  // where the gain changes sign, until the clamp at u_max; C_B never exceeds its maximum.
  ScenarioOptions o;
  o.allow_unreachable = true;
  o.t_end = 60.0;
  const ScenarioResult r = run("unreachable", config(Algorithm::Pid), o);
  double cb_max = 0.0;
  for (const auto& s : r.trajectory) cb_max = std::max(cb_max, s.y);
  const double u_max = o.u_max;
  // Conditional integration stops one integrator step (Ki e dt = 0.95 * 0.41 * 0.01 = 0.004) short
  // of the clamp: the candidate would saturate, so the output is recomputed from the old integral.
  // Where it stops depends on the path (4.9996 with the paper's derivative on the error, 4.9986
  // with the default on the measurement, which has no kick at the setpoint step).
  EXPECT_GT(r.trajectory.back().u, u_max - 4e-3);
  EXPECT_LE(r.trajectory.back().u, u_max);
  EXPECT_LT(cb_max, 1.2661);
  EXPECT_GT(cb_max, 1.25);  // it did get close to the peak on the way
  // And ends at the steady state of the limit, far below the peak: the wrong branch.
  EXPECT_NEAR(r.trajectory.back().y, steadyState(o.model, u_max, 10.0).cb, 1e-3);
  EXPECT_LT(r.trajectory.back().y, 0.9);
}

}  // namespace
}  // namespace cstr
