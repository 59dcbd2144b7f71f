// ModelPredictiveController (algorithm "mpc", docs/mpc.md): the prediction model's derivatives,
// the observers, bumpless start, the input and slew limits, offset-free tracking under model
// mismatch, the branch it holds near the yield peak, the solver's fallback, determinism, and its
// place in the factory and the key table.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "cstr/closed_loop.hpp"
#include "cstr/control_session.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/model_predictive_controller.hpp"
#include "cstr/plant.hpp"
#include "cstr/validation.hpp"
#include "cstr/economic_study.hpp"

namespace cstr {
namespace {

ControllerConfig mpcConfig() {
  ControllerConfig c;
  c.algorithm = Algorithm::Mpc;
  return c;
}

MpcParameters mpcParameters() {
  MpcParameters p;
  p.guard.limits = {0.0, 5.0};
  return p;
}

struct LoopRun {
  std::vector<ClosedLoopSample> trace;
  [[nodiscard]] double maxSlew(double u0) const {
    double worst = 0.0, prev = u0;
    for (const auto& s : trace) {
      worst = std::max(worst, std::abs(s.u - prev));
      prev = s.u;
    }
    return worst;
  }
};

/// The nonlinear plant (CVODE) from the steady state at u0, setpoint r from t = 0.1 min.
LoopRun closedLoop(Controller& ctl, const VanDeVusseParams& plant_params, double u0, double r, double t_end,
                   double caf = 10.0) {
  const ReactorState x0 = steadyState(plant_params, u0, caf);
  NonlinearReactorPlant plant(plant_params, x0);
  ClosedLoopSpec spec;
  spec.t_end = t_end;
  spec.setpoint = {x0.cb, r, 0.1};
  spec.caf = {caf, caf, 0.0};
  spec.u_initial = u0;
  return {runClosedLoop(plant, ctl, spec)};
}

TEST(PredictionModel, SensitivitiesAreTheDerivativesOfTheStep) {
  PredictionModel m{VanDeVusseParams{}};
  m.setDisturbances(10.5, 0.03);
  const Eigen::Vector2d x(3.1, 1.05);
  const double d = 0.8, h = 0.05, e = 1e-6;
  const PredictionStep s = m.step(x, d, h);
  for (int i = 0; i < 2; ++i) {
    Eigen::Vector2d dx = Eigen::Vector2d::Zero();
    dx[i] = e;
    const Eigen::Vector2d fd = (m.step(x + dx, d, h).x - m.step(x - dx, d, h).x) / (2 * e);
    EXPECT_NEAR((s.a.col(i) - fd).lpNorm<Eigen::Infinity>(), 0.0, 1e-8) << i;
  }
  const Eigen::Vector2d fd_u = (m.step(x, d + e, h).x - m.step(x, d - e, h).x) / (2 * e);
  EXPECT_NEAR((s.b - fd_u).lpNorm<Eigen::Infinity>(), 0.0, 1e-8);
}

TEST(PredictionModel, StepsToTheSteadyStateItDeclares) {
  // 400 steps of 0.05 min (20 min, ~50 time constants) end where steadyProduct says.
  PredictionModel m{VanDeVusseParams{}};
  m.setDisturbances(9.0, -0.05);
  Eigen::Vector2d x(1.0, 0.5);
  for (int k = 0; k < 400; ++k) x = m.step(x, 1.1, 0.05).x;
  EXPECT_NEAR(x[1], m.steadyProduct(1.1), 1e-10);
  EXPECT_NEAR(x[0], steadyState(VanDeVusseParams{}, 1.1, 9.0).ca, 1e-10);
}

TEST(ProductBalanceObserver, FindsTheDisturbanceOfAWrongK2) {
  // The plant's k2 is 20 % low: the model sees w = (k2_model - k2_plant) C_B once converged.
  VanDeVusseParams plant;
  plant.k2 *= 0.8;
  const VanDeVusseParams model;
  const ReactorState xs = steadyState(plant, 0.7, 10.0);
  ProductBalanceObserver obs(model);
  obs.update(xs.cb + 0.05, xs.ca, 0.7, 0.01);  // started off the steady state
  for (int k = 0; k < 500; ++k) obs.update(xs.cb, xs.ca, 0.7, 0.01);
  EXPECT_NEAR(obs.disturbance(), (model.k2 - plant.k2) * xs.cb, 1e-6);
  EXPECT_NEAR(obs.cbEstimate(), xs.cb, 1e-8);
}

TEST(Mpc, IsInTheFactoryAndTheKeyTable) {
  EXPECT_EQ(parseAlgorithm("mpc"), Algorithm::Mpc);
  EXPECT_EQ(toString(Algorithm::Mpc), "mpc");
  const auto ctl = makeController(mpcConfig());
  EXPECT_EQ(ctl->algorithm(), "mpc");
  EXPECT_NO_THROW(requireParameterKey(Algorithm::Mpc, "move_weight", true));
  EXPECT_NO_THROW(requireParameterKey(Algorithm::Mpc, "horizon", true));
  EXPECT_THROW(requireParameterKey(Algorithm::Mpc, "kp", true), ParameterError);
  EXPECT_THROW(requireParameterKey(Algorithm::Pid, "horizon", true), ParameterError);
  // The observers' bandwidth is set at start only: a live change would restart the estimates.
  EXPECT_NO_THROW(requireParameterKey(Algorithm::Mpc, "observer_bandwidth", false));
  EXPECT_THROW(requireParameterKey(Algorithm::Mpc, "observer_bandwidth", true), ParameterError);
  ControllerConfig c = mpcConfig();
  c.set("horizon", "20");
  c.set("slew", "0.02");
  EXPECT_EQ(c.mpc.horizon, 20);
  EXPECT_DOUBLE_EQ(c.mpc.slew, 0.02);
  const auto p = makeController(c)->parameters();
  EXPECT_EQ(p.front().first, "horizon");
  EXPECT_DOUBLE_EQ(p.front().second, 20.0);
}

TEST(Mpc, RefusesBadTuningNamingTheKeyValueAndRange) {
  ControllerConfig c = mpcConfig();
  try {
    c.set("horizon", "2.5");
    FAIL() << "a fractional horizon accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("horizon = 2.5"), std::string::npos) << e.what();
  }
  auto ctl = makeController(mpcConfig());
  try {
    ctl->setParameter("move_weight", 0.0);
    FAIL() << "move_weight 0 accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("move_weight = 0 is out of range; allowed: [1e-06, 1000]"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ctl->setParameter("prediction_step", 1.0), ParameterError);
  EXPECT_THROW(ctl->setParameter("kp", 1.0), ParameterError);
  EXPECT_DOUBLE_EQ(ctl->parameters()[2].second, MpcTuning{}.move_weight);         // nothing changed
  EXPECT_THROW(ctl->update(1.1, ProcessMeasurement{1.1}, 0.01), ParameterError);  // C_A is needed
}

TEST(Mpc, StartsBumplessAtASteadyState) {
  const VanDeVusseParams p;
  const ReactorState xs = steadyState(p, p.d_s, p.caf_s);
  ModelPredictiveController ctl(mpcParameters());
  ctl.activate(p.d_s, xs.cb, {xs.cb, xs.ca});
  for (int k = 0; k < 50; ++k) EXPECT_NEAR(ctl.update(xs.cb, {xs.cb, xs.ca}, 0.01), p.d_s, 1e-9) << k;
  // A setpoint step: the first move is at most the slew, from the input in force.
  ModelPredictiveController step(mpcParameters());
  step.activate(0.9, xs.cb, {xs.cb, xs.ca});
  const double u1 = step.update(1.2, {xs.cb, xs.ca}, 0.01);
  EXPECT_LE(std::abs(u1 - 0.9), MpcTuning{}.slew + 1e-15);
}

TEST(Mpc, TracksASetpointStepWithinTheInputAndSlewLimits) {
  MpcParameters prm = mpcParameters();
  prm.tuning.slew = 0.01;  // active on this step: D must move by ~0.2
  ModelPredictiveController ctl(prm);
  const VanDeVusseParams p;
  const LoopRun run = closedLoop(ctl, p, p.d_s, 1.2, 6.0);
  EXPECT_LE(run.maxSlew(p.d_s), 0.01 + 1e-12);
  for (const auto& s : run.trace) {
    EXPECT_GE(s.u, 0.0);
    EXPECT_LE(s.u, 5.0);
  }
  EXPECT_NEAR(run.trace.back().y, 1.2, 1e-5);
  EXPECT_NEAR(run.trace.back().u, inputsForSetpoint(p, 10.0, 1.2).front(), 1e-4);
  EXPECT_EQ(ctl.solverStatus().fallbacks, 0u);
  EXPECT_GE(ctl.solverStatus().solves, run.trace.size() - 1);  // one QP per sample answered
}

TEST(Mpc, IsOffsetFreeOnAMismatchedPlantWithAnUnmeasuredFeedStep) {
  // Plant: k1 +20 %, k2 -20 %, k3 +20 %, C_Af 11 instead of the model's 10.
  VanDeVusseParams plant;
  plant.k1 *= 1.2;
  plant.k2 *= 0.8;
  plant.k3 *= 1.2;
  ModelPredictiveController ctl(mpcParameters());
  const LoopRun run = closedLoop(ctl, plant, 0.5, 1.15, 15.0, 11.0);
  EXPECT_NEAR(run.trace.back().y, 1.15, 1e-5);
  EXPECT_NEAR(run.trace.back().u, inputsForSetpoint(plant, 11.0, 1.15).front(), 1e-3);
}

TEST(Mpc, ReachesASetpointThatTheFeedEstimateAloneCallsUnreachable) {
  // k1 +20 %, k2 -20 %, k3 +20 % (the benchmark's worst plant for cascade-smc): C_Af^ settles at
  // ~8.7 to explain the C_A balance, where the nominal model's peak is below 1.2; the plant holds
  // 1.2 at D = 0.358. With the guard's setpoint clamp the MPC stopped at 1.126 (IAE 1.04).
  VanDeVusseParams plant;
  plant.k1 *= 1.2;
  plant.k2 *= 0.8;
  plant.k3 *= 1.2;
  const double u0 = inputsForSetpoint(plant, 10.0, 1.117).front();
  ModelPredictiveController ctl(mpcParameters());
  const LoopRun run = closedLoop(ctl, plant, u0, 1.2, 8.0);
  EXPECT_NEAR(run.trace.back().y, 1.2, 1e-4);
  EXPECT_NEAR(run.trace.back().u, inputsForSetpoint(plant, 10.0, 1.2).front(), 1e-3);
}

TEST(Mpc, HoldsTheLowBranchNearThePeak) {
  // r = 1.26, 0.006 below the peak: two D hold it, 1.105 and 1.51 (docs/mpc.md, "Branch").
  const VanDeVusseParams p;
  const auto roots = inputsForSetpoint(p, 10.0, 1.26);
  ASSERT_EQ(roots.size(), 2u);
  ModelPredictiveController ctl(mpcParameters());
  const LoopRun run = closedLoop(ctl, p, p.d_s, 1.26, 10.0);
  // The cap is 0.97 D*(C_Af^): it follows the estimate, whose transient moves D* by < 1e-3 here.
  const double d_peak = maximumProduct(p, 10.0).d;
  for (const auto& s : run.trace) EXPECT_LE(s.u, (1.0 - PeakGuardRules{}.margin) * d_peak + 1e-3);
  EXPECT_NEAR(run.trace.back().u, roots.front(), 2e-3);
  EXPECT_NEAR(run.trace.back().y, 1.26, 1e-4);
}

TEST(Mpc, MaximumYieldHoldsTheMostProductLeftOfThePeakAndFollowsTheFeed) {
  // max_yield = 1 ignores the setpoint (1.0 here) and holds u_limit = 0.97 D*(C_Af^), whose C_B is
  // within 0.1 % of the peak's (the top is flat). The feed then rises 10 -> 11, unmeasured: the
  // observers find it, D* moves to 1.299 and the peak to 1.365; a tracking mpc at the first
  // optimum keeps C_B there, the economic one takes the new maximum.
  const VanDeVusseParams p;
  const double margin = PeakGuardRules{}.margin;
  auto run = [&](double max_yield, double r) {
    MpcParameters prm = mpcParameters();
    prm.tuning.max_yield = max_yield;
    ModelPredictiveController ctl(prm);
    NonlinearReactorPlant plant(p, steadyState(p, p.d_s, 10.0));
    ClosedLoopSpec spec;
    spec.t_end = 20.0;
    spec.setpoint = {r, r, 0.0};
    spec.caf = {10.0, 11.0, 8.0};
    spec.u_initial = p.d_s;
    return runClosedLoop(plant, ctl, spec);
  };
  const auto eco = run(1.0, 1.0);
  const auto before = eco[799];  // t = 7.99 min, settled on C_Af = 10
  const double u10 = (1.0 - margin) * maximumProduct(p, 10.0).d;
  EXPECT_NEAR(before.u, u10, 1e-4);
  EXPECT_NEAR(before.y, steadyState(p, u10, 10.0).cb, 1e-4);
  EXPECT_GT(before.y, 0.999 * maximumProduct(p, 10.0).cb);
  const double u11 = (1.0 - margin) * maximumProduct(p, 11.0).d;
  EXPECT_NEAR(eco.back().u, u11, 1e-3);
  EXPECT_NEAR(eco.back().y, steadyState(p, u11, 11.0).cb, 1e-3);
  EXPECT_GT(eco.back().y, 0.998 * maximumProduct(p, 11.0).cb);
  for (const auto& s : eco) EXPECT_LE(s.u, (1.0 - margin) * maximumProduct(p, s.t < 8.0 ? 10.0 : 11.0).d + 2e-3);

  const auto tracking = run(0.0, before.y);  // the same optimum, as a setpoint
  EXPECT_NEAR(tracking.back().y, before.y, 1e-4);
  EXPECT_GT(eco.back().y - tracking.back().y, 0.09);  // the yield a fixed setpoint leaves
}

TEST(Mpc, TheEconomicTargetIsReportedInChargeWithMaximumYieldOnly) {
  const VanDeVusseParams p;
  MpcParameters prm = mpcParameters();
  prm.tuning.max_yield = 1.0;
  ModelPredictiveController ctl(prm);
  EXPECT_FALSE(ctl.economicTarget().has_value()) << "nothing planned yet";
  NonlinearReactorPlant plant(p, steadyState(p, p.d_s, 10.0));
  ClosedLoopSpec spec;
  spec.t_end = 8.0;
  spec.setpoint = {1.0, 1.0, 0.0};
  spec.caf = {10.0, 10.0, 0.0};
  spec.u_initial = p.d_s;
  const auto run = runClosedLoop(plant, ctl, spec);
  // What it aims at is what it holds: the steady C_B at u_limit, within the observers' error.
  ASSERT_TRUE(ctl.economicTarget().has_value());
  EXPECT_NEAR(*ctl.economicTarget(), run.back().y, 1e-3);
  EXPECT_GT(*ctl.economicTarget(), 0.999 * maximumProduct(p, 10.0).cb);
  ctl.setParameter("max_yield", 0.0);
  EXPECT_FALSE(ctl.economicTarget().has_value()) << "back on the setpoint";
  ctl.setParameter("max_yield", 1.0);
  ctl.track(run.back().u, 1.0, {run.back().y, steadyState(p, run.back().u, 10.0).ca}, 0.01);
  EXPECT_FALSE(ctl.economicTarget().has_value()) << "a standby aims at nothing";
  // The laws that regulate to the setpoint have none.
  ControllerConfig pid_config;
  pid_config.algorithm = Algorithm::Pid;
  EXPECT_FALSE(makeController(pid_config)->economicTarget().has_value());
}

TEST(Mpc, ForecastsTheProductItsPlanLeadsToAndTheLoopFollowsIt) {
  // The forecast at t = 0.5 min of a setpoint step, against what the same deterministic loop then
  // measures at each forecast time: on the nominal plant only the re-planning of later samples
  // separates them.
  const VanDeVusseParams p;
  const double t_k = 0.5;
  ModelPredictiveController first(mpcParameters());
  const LoopRun head = closedLoop(first, p, p.d_s, 1.2, t_k);
  const Controller::Forecast f = first.forecast();
  const std::vector<double> forecast(f.c_b.begin(), f.c_b.end());
  ASSERT_EQ(forecast.size(), static_cast<size_t>(MpcTuning{}.horizon));
  EXPECT_EQ(f.step, MpcTuning{}.prediction_step);
  ModelPredictiveController second(mpcParameters());
  const LoopRun run = closedLoop(second, p, p.d_s, 1.2, t_k + 2.0);
  const double answered = head.trace.back().t;  // the sample the forecast starts from
  double worst = 0.0, moved = 0.0;
  for (size_t j = 0; j < forecast.size(); ++j) {
    const double t = answered + static_cast<double>(j + 1) * f.step;
    const auto at = std::min_element(run.trace.begin(), run.trace.end(), [&](const auto& a, const auto& b) {
      return std::abs(a.t - t) < std::abs(b.t - t);
    });
    ASSERT_NEAR(at->t, t, 1e-9);
    worst = std::max(worst, std::abs(forecast[j] - at->y));
    moved = std::max(moved, std::abs(at->y - head.trace.back().y));
  }
  // C_B moves by 0.086 mol/L over the horizon; the forecast misses it by at most 4.5e-4.
  EXPECT_GT(moved, 0.05) << "a horizon in the transient, not a steady state";
  EXPECT_LT(worst, 2e-3) << "moved " << moved;
  // The laws that do not predict, a tracking standby and a reset law forecast nothing.
  ControllerConfig pid_config;
  pid_config.algorithm = Algorithm::Pid;
  EXPECT_TRUE(makeController(pid_config)->forecast().c_b.empty());
  const auto& last = run.trace.back();
  second.track(last.u, 1.2, {last.y, last.ca}, 0.01);
  EXPECT_TRUE(second.forecast().c_b.empty());
  first.reset();
  EXPECT_TRUE(first.forecast().c_b.empty());
}

TEST(YieldLoss, IsTheIntegralOfTheGapToTheOptimumAtEachSamplesFeed) {
  const VanDeVusseParams p;
  std::vector<ClosedLoopSample> run;
  for (int k = 0; k <= 1000; ++k) {
    const double t = 0.01 * k, caf = 9.0 + 0.2 * t;  // a feed ramp 9 -> 11 over 10 min
    run.push_back({t, 0.0, maximumProduct(p, caf).cb - (t >= 5.0 ? 0.01 : 0.0), 0.0, caf, 0.0});
  }
  const YieldLoss all = yieldLoss(p, run, 0.0, 10.0);
  EXPECT_NEAR(all.lost, 0.01 * 5.0, 0.01 * 0.01);  // 5 min 0.01 below, less half a trapezoid at the edge
  EXPECT_GT(all.optimum, 10.0 * 1.05);
  EXPECT_NEAR(yieldLoss(p, run, 0.0, 4.99).lost, 0.0, 1e-12) << "at the optimum: nothing lost";
  EXPECT_THROW((void)yieldLoss(p, run, 20.0, 30.0), ParameterError);
}

TEST(Mpc, MaximumYieldLosesATenthOfWhatAFixedSetpointLosesThroughAFeedRamp) {
  // cstr-sim economic's experiment (runFeedRamp): the feed ramped 9 -> 11 mol/L over 20 min,
  // unmeasured, both laws behind the yield-peak guard as live. The fixed setpoint is today's
  // optimum, 1.266: out of reach while the feed is low, left behind as it rises.
  const VanDeVusseParams p;
  const FeedRamp ramp;
  const auto lost = [&](Algorithm algorithm, bool max_yield) {
    ControllerConfig cfg;
    cfg.algorithm = algorithm;
    cfg.set("preset", "derived");
    if (max_yield) cfg.set("max_yield", "1");
    auto law = makeController(cfg);
    const auto run = runFeedRamp(p, *law, ramp);
    EXPECT_NEAR(run[1500].caf, 10.0, 1e-12) << "half way up the ramp, at 15 min";
    return yieldLoss(p, run, ramp.ramp_start, ramp.t_end).fraction();
  };
  // Measured: 0.347 % and 3.79 % (cstr-sim economic prints the same runs).
  const double economic = lost(Algorithm::Mpc, true), fixed = lost(Algorithm::CascadeSmc, false);
  EXPECT_LT(economic, 0.0045) << "of the product the plant could make";
  EXPECT_GT(fixed, 8.0 * economic) << "economic " << economic;
}

TEST(Mpc, MaximumYieldIsAKeyOfTheTableAndRefusesAnythingButZeroOrOne) {
  ControllerConfig c = mpcConfig();
  c.set("max_yield", "1");
  EXPECT_EQ(c.mpc.max_yield, 1.0);
  ModelPredictiveController ctl(mpcParameters());
  ctl.setParameter("max_yield", 1.0);
  const auto params = ctl.parameters();
  EXPECT_NE(std::find(params.begin(), params.end(), std::make_pair(std::string("max_yield"), 1.0)), params.end());
  try {
    ctl.setParameter("max_yield", 0.5);
    FAIL() << "max_yield = 0.5 was accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("max_yield"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("0.5"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(requireParameterKey(Algorithm::Mpc, "max_yield", true));  // a live key
}

TEST(Mpc, ComesBackFromTheHighBranch) {
  // Started on the high branch (D = 2.5, C_B = 1.162): the plan descends at the guard's recovery
  // rate and settles on the low root of r = 1.1, not on the high one beside it.
  const VanDeVusseParams p;
  const auto roots = inputsForSetpoint(p, 10.0, 1.1);
  ASSERT_EQ(roots.size(), 2u);
  ModelPredictiveController ctl(mpcParameters());
  const LoopRun run = closedLoop(ctl, p, 2.5, 1.1, 10.0);
  EXPECT_NEAR(run.trace.back().u, roots.front(), 1e-3);
  EXPECT_NEAR(run.trace.back().y, 1.1, 1e-4);
  EXPECT_GT(std::abs(roots.back() - roots.front()), 1.0);  // the two branches are far apart
}

TEST(Mpc, FallsBackToThePreviousPlanWhenTheSolverRunsOut) {
  MpcParameters prm = mpcParameters();
  prm.solver.max_iterations = 1;
  ModelPredictiveController ctl(prm);
  const VanDeVusseParams p;
  const LoopRun run = closedLoop(ctl, p, p.d_s, 1.2, 1.0);
  EXPECT_GT(ctl.solverStatus().fallbacks, 0u);
  EXPECT_LE(run.maxSlew(p.d_s), prm.tuning.slew + 1e-12);
  for (const auto& s : run.trace) EXPECT_TRUE(std::isfinite(s.u));
}

TEST(Mpc, AlignsOnTheAppliedInputAndRetunesBumplessly) {
  const VanDeVusseParams p;
  const ReactorState xs = steadyState(p, p.d_s, p.caf_s);
  ModelPredictiveController ctl(mpcParameters());
  ctl.activate(p.d_s, xs.cb, {xs.cb, xs.ca});
  (void)ctl.update(xs.cb, {xs.cb, xs.ca}, 0.01);
  ctl.align(0.8);  // another controller applied 0.8
  EXPECT_LE(std::abs(ctl.update(xs.cb, {xs.cb, xs.ca}, 0.01) - 0.8), MpcTuning{}.slew + 1e-15);
  const double before = ctl.update(xs.cb, {xs.cb, xs.ca}, 0.01);
  ctl.setParameter("horizon", 12);
  ctl.setParameter("move_weight", 0.5);
  EXPECT_LE(std::abs(ctl.update(xs.cb, {xs.cb, xs.ca}, 0.01) - before), MpcTuning{}.slew + 1e-15);
  EXPECT_EQ(ctl.plan().size(), 12u);
}

TEST(Mpc, TakesOverBumplesslyBehindTheControlSession) {
  // The loop as cstr-controller runs it: a ControlSession with the reactor's guard. Another
  // controller ("pid") holds D_s at the steady state; mpc answers every sample as a standby
  // (aligned on the applied input), then the plant applies mpc's answers and a setpoint step follows.
  const ControllerConfig cfg = mpcConfig();
  ControlSession session(SessionConfig{"mpc", 0.01, 3.0}, makeController(cfg), reactorGuard(cfg));
  const VanDeVusseParams p;
  NonlinearReactorPlant plant(p, steadyState(p, p.d_s, p.caf_s));
  const double r0 = plant.state().cb;
  double u = p.d_s;
  double worst_bump = 0.0, worst_slew = 0.0;
  for (uint64_t k = 1; k <= 600; ++k) {
    const bool ours = k > 200;
    const double r = k > 300 ? 1.2 : r0;
    const ReactorState x = plant.state();
    const Sample m{k, 0.01 * static_cast<double>(k), r, x.cb, x.ca, u, k - 1, ours ? "mpc" : "pid", true, 10.0};
    const Answer a = session.onSample(m);
    ASSERT_EQ(a.kind, Answer::Kind::Answered) << k;
    if (!ours) worst_bump = std::max(worst_bump, std::abs(a.u - u));
    if (ours) {
      worst_slew = std::max(worst_slew, std::abs(a.u - u));
      u = a.u;
    }
    plant.step(u, 10.0, 0.01);
  }
  EXPECT_LE(worst_bump, 1e-3);  // issue 26: |bump| <= 1e-3 1/min at a swap
  EXPECT_LE(worst_slew, MpcTuning{}.slew + 1e-12);
  EXPECT_NEAR(plant.state().cb, 1.2, 2e-3);  // 3 min after the step
}

TEST(Mpc, ReproducesEveryCommandToTheBit) {
  // The historian's re-execution runs the same code on the same samples: the same commands.
  const VanDeVusseParams p;
  auto a = makeController(mpcConfig());
  auto b = makeController(mpcConfig());
  const LoopRun ra = closedLoop(*a, p, p.d_s, 1.22, 3.0);
  const LoopRun rb = closedLoop(*b, p, p.d_s, 1.22, 3.0);
  ASSERT_EQ(ra.trace.size(), rb.trace.size());
  for (size_t k = 0; k < ra.trace.size(); ++k) ASSERT_EQ(ra.trace[k].u, rb.trace[k].u) << k;
}

}  // namespace
}  // namespace cstr
