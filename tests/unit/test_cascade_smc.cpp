// Cascade sliding-mode controller (docs/sliding-mode-design.md): the derivation's claims checked
// numerically (relative degree, zero dynamics, reduced outer model, boundary layer), bumpless
// activation and retune, and the issue-15 goals against the IMC-PID. Also the paper hybrid's
// boundary-layer bound (eq. SM-11), which corrects paper-reproduction.md section 5.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cstr/cascade_sliding_mode_controller.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/linearization.hpp"
#include "cstr/scenario.hpp"
#include "cstr/sliding_mode_analysis.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

ControllerConfig cascade() {
  ControllerConfig c;
  c.algorithm = Algorithm::CascadeSmc;
  return c;
}

ControllerConfig imcPid() {
  ControllerConfig c;
  c.algorithm = Algorithm::ImcPid;
  c.preset = GainPreset::Derived;
  return c;
}

ScenarioResult run(const std::string& scenario, const ControllerConfig& c, const ScenarioOptions& o = {}) {
  return runScenario(makeScenario(scenario, o), o, c, std::string(toString(c.algorithm)));
}

TEST(CascadeSmc, SurfaceOnCaHasRelativeDegreeOneWhereThePapersHasZero) {
  // sigma = C_A - C_A* does not contain D; its derivative does, with coefficient C_Af - C_A
  // (eq. SM-2). The paper's S = de/dt + c e = -dC_B/dt + c e contains D itself, with C_B (eq. SM-9).
  const VanDeVusseParams p;
  const ReactorState x = steadyState(p, p.d_s, p.caf_s);
  const double h = 1e-6;
  const ReactorState up = reactorDerivatives(p, x, p.d_s + h, p.caf_s);
  const ReactorState dn = reactorDerivatives(p, x, p.d_s - h, p.caf_s);
  const double dsigma_dot_dd = (up.ca - dn.ca) / (2 * h);
  const double ds_dd = -(up.cb - dn.cb) / (2 * h);
  EXPECT_NEAR(dsigma_dot_dd, p.caf_s - x.ca, 1e-7);  // 7: relative degree one
  EXPECT_NEAR(ds_dd, x.cb, 1e-7);                    // 1.117: relative degree zero
}

TEST(CascadeSmc, EquivalentControlHoldsTheSurface) {
  // D_eq of eq. SM-3 makes dsigma/dt = 0 for a constant C_A* with the model's C_Af.
  const CascadeSmcParameters prm{cascadeOuterGains(VanDeVusseParams{}, 0.5), 5.0, 0.25, {}, {0.0, 5.0}};
  const CascadeSlidingModeController ctl(prm);
  for (double ca : {1.0, 3.0, 5.0}) {
    const ReactorState dx = reactorDerivatives(prm.model, {ca, 1.0}, ctl.equivalentControl(ca), prm.model.caf_s);
    EXPECT_NEAR(dx.ca, 0.0, 1e-12) << ca;
  }
}

TEST(CascadeSmc, ZeroDynamicsDecayAtMinusDPlusK2) {
  // With the outer loop off (Kc = Ki = 0) C_A* stays where activation put it; on sigma = 0 what
  // is left is dC_B/dt = -(D_eq + k2) C_B + k1 C_A* (eq. SM-5): C_B decays at D_s + k2 = 2.2381.
  ControllerConfig c = cascade();
  c.gains = PidGains{0.0, 0.0, 0.0};
  auto ctl = makeController(c);
  const VanDeVusseParams p;
  const ReactorState xs = steadyState(p, p.d_s, p.caf_s);
  NonlinearReactorPlant plant(p, {xs.ca, xs.cb + 0.05});
  ClosedLoopSpec spec;
  spec.t_end = 2.0;
  spec.setpoint = {xs.cb, xs.cb, 0.0};
  spec.caf = {p.caf_s, p.caf_s, 0.0};
  spec.u_initial = p.d_s;
  const auto tr = runClosedLoop(plant, *ctl, spec);
  const auto& a = tr[50];   // t = 0.5
  const auto& b = tr[150];  // t = 1.5
  const double rate = std::log((b.y - xs.cb) / (a.y - xs.cb)) / (b.t - a.t);
  EXPECT_NEAR(rate, -(p.d_s + p.k2), 1e-3 * (p.d_s + p.k2));
  EXPECT_NEAR(b.ca, xs.ca, 1e-9);  // the surface held C_A
}

TEST(CascadeSmc, OuterModelCarriesThePlantsRightHalfPlaneZero) {
  // Eq. SM-7: Ko is the slope of C_B over C_A along the steady states, and the zero is the
  // plant's own (state feedback cannot move it), beta = 0.35493 min.
  const VanDeVusseParams p;
  const CascadeOuterModel m = cascadeOuterModel(p, p.d_s, p.caf_s);
  const double h = 1e-5;
  const ReactorState hi = steadyState(p, p.d_s + h, p.caf_s), lo = steadyState(p, p.d_s - h, p.caf_s);
  EXPECT_NEAR(m.ko, (hi.cb - lo.cb) / (hi.ca - lo.ca), 1e-8);
  const SecondOrderRhpZero g = normalise(transferFunction(linearize(p, operatingPoint(p, p.d_s, p.caf_s)), 0));
  EXPECT_NEAR(m.beta, g.beta, 1e-12);
  EXPECT_NEAR(m.tau, 1.0 / (p.d_s + p.k2), 1e-12);
  const PidGains k = cascadeOuterGains(p, 0.5);
  EXPECT_NEAR(k.kp, m.tau / (m.ko * (m.beta + 0.5)), 1e-12);
  EXPECT_NEAR(k.ki, k.kp / m.tau, 1e-12);
}

TEST(CascadeSmc, BoundaryLayerRemovesChatteringAndTooThinALayerBringsItBack) {
  // Inside the layer sigma_(k+1) = (1 - eta dt / phi) sigma_k (eq. SM-12): 0.8 at the defaults,
  // monotone, so the input settles. phi = 0.01 makes it -4: the sampled relay chatters.
  const ScenarioResult good = run("disturbance", cascade());
  double tail = 0.0;
  for (std::size_t k = 1000; k < good.trajectory.size(); ++k)
    tail += std::abs(good.trajectory[k].u - good.trajectory[k - 1].u);
  EXPECT_LT(tail, 1e-4);  // last 5 min: the input is at rest, no limit cycle
  EXPECT_LT(good.metrics.settling_time, 2.0);
  ControllerConfig thin = cascade();
  thin.phi_ca = 0.01;
  EXPECT_GT(run("disturbance", thin).metrics.u_total_variation, 100.0 * good.metrics.u_total_variation);
}

TEST(CascadeSmc, ActivationIsBumpless) {
  // Activated with u0 in force, the next update moves u only by the outer integrator's step:
  // C_A* grows by Ki e dt, and inside the layer D by eta / (phi (C_Af^ - C_A)) times that (eq. SM-4).
  auto ctl = makeController(cascade());
  const double u0 = 0.62, r = 1.15, cb = 1.117, ca = 3.05, dt = 0.01;
  ctl->activate(u0, r, {cb, ca});
  const ControllerConfig c = cascade();
  const double ki = resolveGains(c).ki;
  const double expected = u0 + c.eta / (c.phi_ca * (c.model.caf_s - ca)) * ki * (r - cb) * dt;
  EXPECT_NEAR(ctl->update(r, {cb, ca}, dt), expected, 1e-12);
}

TEST(CascadeSmc, HotSwapFromTheImcPidIsBumpless) {
  // The IMC-PID runs the feed disturbance; the cascade tracks in standby and takes over at 3 min.
  const ScenarioOptions o;
  const ScenarioDefinition s = makeScenario("disturbance", o);
  ControllerConfig a = imcPid(), b = cascade();
  a.limits = b.limits = s.limits;
  auto pid = makeController(a);
  auto smc = makeController(b);
  auto plant = makePlant(s, o);
  double u = s.spec.u_initial;
  pid->activate(u, s.spec.setpoint.before, {plant->output(), plant->state().ca});
  smc->activate(u, s.spec.setpoint.before, {plant->output(), plant->state().ca});
  double bump = 0.0;
  for (int k = 0; k < 600; ++k) {
    const double t = k * s.spec.dt;
    const ProcessMeasurement y{plant->output(), plant->state().ca};
    const double r = s.spec.setpoint.at(t);
    double next = 0.0;
    if (k < 300) {
      next = pid->update(r, y, s.spec.dt);
      smc->track(next, r, y, s.spec.dt);
    } else {
      next = smc->update(r, y, s.spec.dt);
    }
    if (k == 300) bump = std::abs(next - u);
    u = next;
    plant->step(u, s.spec.caf.at(t), s.spec.dt);
  }
  // Measured 2.1e-5 1/min; the feed step moved D by about 0.12 1/min, which a cascade without
  // standby tracking would jump back by.
  EXPECT_LT(bump, 1e-3);
  EXPECT_NEAR(plant->output(), s.spec.setpoint.after, 1e-3);
}

TEST(CascadeSmc, RetuneAndAlignAreBumpless) {
  auto ctl = makeController(cascade());
  const double r = 1.117, cb = 1.117, ca = 3.0, dt = 0.01;  // e = 0: no integrator step
  ctl->activate(0.58, r, {cb, ca});
  const double u1 = ctl->update(r, {cb, ca}, dt);
  for (const char* key : {"eta", "phi_ca", "kp"}) {
    ctl->setParameter(key, 2.0);
    EXPECT_NEAR(ctl->update(r, {cb, ca}, dt), u1, 1e-12) << key;
  }
  ctl->align(0.6);  // another controller applied 0.6: continue from it
  EXPECT_NEAR(ctl->update(r, {cb, ca}, dt), 0.6, 1e-12);
  EXPECT_THROW(ctl->setParameter("kd", 0.1), ParameterError);
  EXPECT_THROW(ctl->setParameter("eta", -1.0), ParameterError);
  EXPECT_NEAR(ctl->update(r, {cb, ca}, dt), 0.6, 1e-12);  // a refused change changes nothing
}

TEST(CascadeSmc, NeedsTheCaMeasurementAndTheNonlinearPlant) {
  auto ctl = makeController(cascade());
  EXPECT_THROW(ctl->activate(0.57, 1.117, ProcessMeasurement(1.117)), ParameterError);
  EXPECT_THROW((void)ctl->update(1.117, ProcessMeasurement(1.117), 0.01), ParameterError);
  EXPECT_THROW((void)run("paper", cascade()), ParameterError);
  EXPECT_EQ(parseAlgorithm("cascade-smc"), Algorithm::CascadeSmc);
  ControllerConfig c = cascade();
  c.set("eta", "3");
  c.set("phi_ca", "0.1");
  EXPECT_DOUBLE_EQ(c.eta, 3.0);
  EXPECT_DOUBLE_EQ(c.phi_ca, 0.1);
  c.set("kd", "0.2");
  EXPECT_THROW(c.validate(), ParameterError);
  EXPECT_EQ(makeController(cascade())->algorithm(), "cascade-smc");
}

// Issue 15's goals, on the nominal model unless stated (docs/sliding-mode-design.md, table).
TEST(CascadeSmc, FeedDisturbanceIaeAtLeastAQuarterBelowTheImcPid) {
  for (const char* scenario : {"disturbance", "disturbance-down"}) {
    const ScenarioResult ref = run(scenario, imcPid()), ours = run(scenario, cascade());
    EXPECT_LT(ours.metrics.iae, 0.75 * ref.metrics.iae) << scenario;
    EXPECT_LT(ours.metrics.u_total_variation, 2.0 * ref.metrics.u_total_variation) << scenario;
    EXPECT_TRUE(std::isfinite(ours.metrics.settling_time)) << scenario;
  }
}

TEST(CascadeSmc, SetpointStepsWithinTenPercentOfTheImcPid) {
  for (double target : {1.20, 1.05}) {
    ScenarioOptions o;
    o.setpoint = target;
    const char* name = target > 1.117 ? "step-up" : "step-down";
    EXPECT_LT(run(name, cascade(), o).metrics.iae, 1.1 * run(name, imcPid(), o).metrics.iae) << target;
  }
}

TEST(CascadeSmc, WorstCaseOverTheMismatchGridNoWorseThanTheImcPid) {
  // Plant k1, k2, k3 each at 0.8, 1, 1.2 x the model's; plants that cannot hold C_B = 1.117 are
  // left out (no controller can), as cstr-sim benchmark does.
  double worst_ref = 0.0, worst_ours = 0.0;
  int plants = 0;
  for (double f1 : {0.8, 1.0, 1.2})
    for (double f2 : {0.8, 1.0, 1.2})
      for (double f3 : {0.8, 1.0, 1.2}) {
        ScenarioOptions o;
        VanDeVusseParams p;
        p.k1 *= f1;
        p.k2 *= f2;
        p.k3 *= f3;
        if (!reachableSet(p, p.caf_s, 0.0, o.u_max).contains(steadyState(o.model, o.model.d_s, o.model.caf_s).cb))
          continue;
        o.plant_model = p;
        ++plants;
        worst_ref = std::max(worst_ref, run("disturbance", imcPid(), o).metrics.iae);
        worst_ours = std::max(worst_ours, run("disturbance", cascade(), o).metrics.iae);
      }
  EXPECT_EQ(plants, 20);
  EXPECT_LT(worst_ours, worst_ref);
}

TEST(CascadeSmc, MeasurementNoiseMovesTheInputLessThanTwiceTheImcPid) {
  ScenarioOptions o;
  o.noise_sd_cb = o.noise_sd_ca = 0.002;
  const ScenarioResult ref = run("disturbance", imcPid(), o), ours = run("disturbance", cascade(), o);
  EXPECT_LT(ours.metrics.u_total_variation, 2.0 * ref.metrics.u_total_variation);
  EXPECT_LT(ours.metrics.iae, ref.metrics.iae);
}

TEST(CascadeSmc, ThreeSamplesOfCommandDeadTimeKeepItSettled) {
  // The benchmark's dead-time case: with eta dt / phi = 0.2 the delayed layer loop of eq. SM-12
  // keeps its roots inside the unit circle; phi_ca = 0.05 (eta dt / phi = 1) does not.
  ScenarioOptions o;
  o.delay_samples = 3;
  const ScenarioResult ref = run("disturbance", imcPid(), o), ours = run("disturbance", cascade(), o);
  EXPECT_LT(ours.metrics.iae, 0.75 * ref.metrics.iae);
  EXPECT_LT(ours.metrics.u_total_variation, 2.0 * ref.metrics.u_total_variation);
  ControllerConfig thin = cascade();
  thin.phi_ca = 0.05;
  EXPECT_GT(run("disturbance", thin, o).metrics.u_total_variation, 100.0 * ours.metrics.u_total_variation);
}

TEST(HybridBoundaryLayer, BoundHasTwoPathsAndMatchesTheMeasuredThreshold) {
  // Eq. SM-11: phi > C_Bs K / (1 - C_Bs Kd) = 0.1887 with the printed gains, not C_Bs K = 0.112
  // (which forgets the PID's derivative path). The sampled loop's exact bound is 0.1909.
  const VanDeVusseParams p;
  const PidGains printed = ImcPidTuning::paperPrinted();
  const SlidingModeParameters smc;  // K = c = 0.1 (section 5)
  const double bound = hybridBoundaryLayerBound(p, printed, smc);
  const double cbs = steadyState(p, p.d_s, p.caf_s).cb;
  EXPECT_NEAR(bound, cbs * 0.1 / (1.0 - cbs * printed.kd), 1e-12);
  EXPECT_NEAR(bound, 0.18874, 1e-5);
  const double sampled = hybridSampledBoundaryLayerBound(p, printed, smc, 0.01);
  EXPECT_NEAR(sampled, bound, 0.03 * bound);
  // The paper study, boundary-layer hybrid: chattering just below the sampled bound and above
  // the old 0.112, none just above it (the IMC-PID alone moves the input by 36.6 there).
  auto tv = [&](double phi) {
    ControllerConfig c;
    c.algorithm = Algorithm::Hybrid;
    c.preset = GainPreset::Paper;
    c.smc.switching = SwitchingFunction::BoundaryLayer;
    c.smc.phi = phi;
    return run("paper", c).metrics.u_total_variation;
  };
  const double above = tv(1.03 * sampled);
  EXPECT_LT(above, 40.0);
  EXPECT_GT(tv(0.97 * sampled), 1.5 * above);
  EXPECT_GT(tv(0.12), 1.5 * above);
}

}  // namespace
}  // namespace cstr
