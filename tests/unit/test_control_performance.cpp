// ControlPerformanceMonitor: saturation, deviation and Hägglund's oscillation detection on
// sampled signals made here (steps, damped responses, sines, seeded noise) and on the real loop.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <string>

#include "cstr/control_performance.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/plant.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

constexpr double kDt = 0.01;         // [min] the plant's sample at time_scale 1
constexpr double kR0 = 52.5 / 47.0;  // C_B at the design point [mol/L]

PerformanceSample sample(double t, double r, double cb, double d = 4.0 / 7.0) {
  PerformanceSample s;
  s.model_time_min = t;
  s.setpoint = r;
  s.c_b = cb;
  s.u_applied = d;
  s.u_min = 0.0;
  s.u_max = 5.0;
  return s;
}

// Unit step response of a second-order loop, omega_n [rad/min], damping zeta < 1.
double secondOrderStep(double t, double omega_n, double zeta) {
  if (t <= 0.0) return 0.0;
  const double wd = omega_n * std::sqrt(1.0 - zeta * zeta);
  const double phase = std::acos(zeta);
  return 1.0 - std::exp(-zeta * omega_n * t) * std::sin(wd * t + phase) / std::sqrt(1.0 - zeta * zeta);
}

struct Trace {
  bool ever_saturated = false, ever_deviating = false, ever_oscillating = false;
  double first_oscillating = -1.0;
  PerformanceState last;
};

// Feeds samples t in [t0, t1) every kDt.
Trace feed(ControlPerformanceMonitor& m, double t0, double t1, const std::function<PerformanceSample(double)>& make) {
  Trace run;
  const int n = static_cast<int>(std::lround((t1 - t0) / kDt));
  for (int k = 0; k < n; ++k) {
    const double t = t0 + k * kDt;
    run.last = m.update(make(t));
    run.ever_saturated |= run.last.saturated;
    run.ever_deviating |= run.last.deviating;
    if (run.last.oscillating && run.first_oscillating < 0.0) run.first_oscillating = t;
    run.ever_oscillating |= run.last.oscillating;
  }
  return run;
}

// The saturation tests below were written against a 2 min on-time; the default is longer (5 min)
// since a hybrid held D at 0 for 2.1 min on an ordinary setpoint move down from the peak.
PerformanceRules twoMinuteSaturation() {
  PerformanceRules r;
  r.saturation_time_min = 2.0;
  return r;
}

TEST(PerformanceRules, DefaultsAreValidAndABadFieldIsNamed) {
  EXPECT_NO_THROW(PerformanceRules{}.validate());
  EXPECT_NEAR(PerformanceRules{}.iaeLimit(), 0.01 * 0.15 / std::numbers::pi, 1e-15);
  auto message = [](const PerformanceRules& r) {
    try {
      r.validate();
    } catch (const ParameterError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  PerformanceRules r;
  r.deviation_limit = -0.05;
  EXPECT_NE(message(r).find("deviation_limit = -0.05"), std::string::npos) << message(r);
  r = {};
  r.supervision_window_min = 0.5;  // 11 half periods of 0.15 min do not fit
  EXPECT_NE(message(r).find("supervision_window_min"), std::string::npos) << message(r);
  r = {};
  r.crossing_band = 0.01;
  EXPECT_NE(message(r).find("crossing_band"), std::string::npos) << message(r);
  r = {};
  r.u_max = -1.0;
  EXPECT_NE(message(r).find("u_min"), std::string::npos) << message(r);
  r = {};
  r.deviation_clear_fraction = 1.5;
  EXPECT_THROW(ControlPerformanceMonitor{r}, ParameterError);
}

TEST(ControlPerformance, SaturationIsRaisedAfterItsTimeAtALimitAndClearsWhenDLeavesIt) {
  ControlPerformanceMonitor m{twoMinuteSaturation()};
  feed(m, 0.0, 1.0, [](double t) { return sample(t, kR0, kR0); });
  // D at the upper limit from t = 1: not saturated for 2 min, then saturated.
  Trace before = feed(m, 1.0, 2.98, [](double t) { return sample(t, 1.3, 1.2, 5.0); });
  EXPECT_FALSE(before.ever_saturated);
  EXPECT_EQ(before.last.saturation_side, SaturationSide::High);
  Trace after = feed(m, 2.98, 3.1, [](double t) { return sample(t, 1.3, 1.2, 5.0); });
  ASSERT_TRUE(after.last.saturated);
  EXPECT_NEAR(after.last.saturated_for_min, 2.09, 1e-6);
  EXPECT_NE(after.last.saturated_text.find("upper limit 5 1/min for 2.09 min"), std::string::npos)
      << after.last.saturated_text;
  // Within the deadband (beyond the tolerance) it stays; beyond it, it clears.
  EXPECT_TRUE(m.update(sample(3.1, 1.3, 1.2, 4.992)).saturated);
  const PerformanceState left = m.update(sample(3.11, 1.3, 1.2, 4.9));
  EXPECT_FALSE(left.saturated);
  EXPECT_EQ(left.saturation_side, SaturationSide::None);
  // The lower limit from the rules when the sample carries none.
  Trace low = feed(m, 4.0, 6.5, [](double t) {
    PerformanceSample s = sample(t, 1.0, 1.1, 0.0);
    s.u_min = s.u_max = std::nan("");
    return s;
  });
  EXPECT_TRUE(low.last.saturated);
  EXPECT_EQ(low.last.saturation_side, SaturationSide::Low);
  EXPECT_NE(low.last.saturated_text.find("lower limit 0 1/min"), std::string::npos) << low.last.saturated_text;
}

TEST(ControlPerformance, DeviationIsRaisedAfterNTimeConstantsAndClearsBelowItsDeadband) {
  ControlPerformanceMonitor m;
  feed(m, 0.0, 5.0, [](double t) { return sample(t, kR0, kR0); });
  // A load pushes C_B 0.06 mol/L below the setpoint from t = 5: 4 min (10 x 0.4) to alarm.
  Trace early = feed(m, 5.0, 8.95, [](double t) { return sample(t, kR0, kR0 - 0.06); });
  EXPECT_FALSE(early.ever_deviating);
  Trace late = feed(m, 8.95, 9.1, [](double t) { return sample(t, kR0, kR0 - 0.06); });
  ASSERT_TRUE(late.last.deviating);
  EXPECT_NEAR(late.last.deviation, 0.06, 1e-9);
  EXPECT_NE(late.last.deviation_text.find("|r - C_B| = 0.06 mol/L"), std::string::npos) << late.last.deviation_text;
  EXPECT_NE(late.last.deviation_text.find("above 0.05 mol/L for 4.09 min (alarm after 4 min = 10 x 0.4 min)"),
            std::string::npos)
      << late.last.deviation_text;
  // Recovering into the deadband (0.04..0.05) keeps it; below 0.8 x 0.05 clears it.
  EXPECT_TRUE(feed(m, 9.1, 12.0, [](double t) { return sample(t, kR0, kR0 - 0.045); }).last.deviating);
  EXPECT_FALSE(m.update(sample(12.0, kR0, kR0 - 0.039)).deviating);
  // Noise across the limit does not restart the timer while it stays above the deadband.
  Trace chatter = feed(m, 12.01, 16.2, [](double t) {
    const bool odd = std::lround(t / kDt) % 2 != 0;
    return sample(t, kR0, kR0 - (odd ? 0.055 : 0.045));
  });
  EXPECT_TRUE(chatter.last.deviating);
}

TEST(ControlPerformance, ANormalSetpointStepIsNoDeviationButAnUnreachableOneIs) {
  ControlPerformanceMonitor m;
  feed(m, 0.0, 5.0, [](double t) { return sample(t, kR0, kR0); });
  // Step 0.2 at t = 5, slow but normal: |e| > 0.05 for about 2.5 min.
  auto slow = [](double t) {
    const double r = kR0 + 0.2;
    return sample(t, r, kR0 + 0.2 * secondOrderStep(t - 5.0, 1.5, 0.9));
  };
  Trace settling = feed(m, 5.0, 20.0, slow);
  EXPECT_FALSE(settling.ever_deviating);
  EXPECT_FALSE(settling.ever_oscillating);
  // Back down, then a setpoint the plant cannot reach: e stays 0.1 mol/L. The settle allowance
  // (3 min) and then N time constants (4 min) pass before it is an alarm.
  feed(m, 20.0, 25.0, [](double t) { return sample(t, kR0, kR0); });
  Trace unreachable = feed(m, 25.0, 31.95, [](double t) { return sample(t, 1.3, 1.2); });
  EXPECT_FALSE(unreachable.ever_deviating);
  EXPECT_TRUE(feed(m, 31.95, 32.1, [](double t) { return sample(t, 1.3, 1.2); }).last.deviating);
  // A new setpoint restarts the timer (the step has its time again).
  EXPECT_FALSE(m.update(sample(32.1, 1.31, 1.2)).deviating);
}

TEST(ControlPerformance, ALimitCycleIsReportedWithinItsWindowAndClearsWhenItStops) {
  for (double period : {0.1, 0.3, 0.5, 1.0}) {
    ControlPerformanceMonitor m;
    feed(m, 0.0, 2.0, [](double t) { return sample(t, kR0, kR0); });
    auto cycle = [period](double t) {
      return sample(t, kR0, kR0 + 0.02 * std::sin(2.0 * std::numbers::pi * (t - 2.0) / period));
    };
    Trace on = feed(m, 2.0, 2.0 + m.rules().supervision_window_min, cycle);
    ASSERT_TRUE(on.ever_oscillating) << "period " << period << ": " << on.last.load_disturbances;
    // At the 11th half period's end (5.5 periods; e first leaves the crossing band after 0.04).
    EXPECT_NEAR(on.first_oscillating, 2.0 + 5.54 * period, 0.1 * period + 2 * kDt) << period;
    EXPECT_NE(on.last.oscillation_text.find("more than 10 load disturbances"), std::string::npos)
        << on.last.oscillation_text;
    EXPECT_FALSE(on.ever_deviating);
    // Stopped, it clears once the window has forgotten enough of them.
    Trace off = feed(m, 2.0 + m.rules().supervision_window_min, 20.0, [](double t) { return sample(t, kR0, kR0); });
    EXPECT_FALSE(off.last.oscillating) << period;
    EXPECT_EQ(off.last.load_disturbances, 0) << period;
  }
}

TEST(ControlPerformance, ADampedStepResponseAndNoiseAreNoOscillation) {
  // Setpoint steps of +-0.2 every 10 min with two visible overshoots (zeta = 0.3: 37 %, 14 %).
  ControlPerformanceMonitor m;
  Trace steps = feed(m, 0.0, 60.0, [](double t) {
    const int n = static_cast<int>(t / 10.0);
    const double from = (n % 2 == 0) ? kR0 - 0.2 : kR0, to = (n % 2 == 0) ? kR0 : kR0 - 0.2;
    return sample(t, to, from + (to - from) * secondOrderStep(t - 10.0 * n, 4.0, 0.3));
  });
  EXPECT_FALSE(steps.ever_oscillating);
  EXPECT_FALSE(steps.ever_deviating);
  // White noise, sigma = 0.002 mol/L, on a steady loop for an hour.
  ControlPerformanceMonitor quiet;
  std::mt19937 rng(20240601);
  std::normal_distribution<double> noise(0.0, 0.002);
  Trace noisy = feed(quiet, 0.0, 60.0, [&](double t) { return sample(t, kR0, kR0 + noise(rng)); });
  EXPECT_FALSE(noisy.ever_oscillating);
  EXPECT_FALSE(noisy.ever_deviating);
  EXPECT_FALSE(noisy.ever_saturated);
  EXPECT_EQ(noisy.last.load_disturbances, 0);
  // A small cycle (half the amplitude a) under the same noise never counts either.
  ControlPerformanceMonitor small;
  Trace tiny = feed(small, 0.0, 30.0, [&](double t) {
    return sample(t, kR0, kR0 + 0.005 * std::sin(2.0 * std::numbers::pi * t / 0.5) + noise(rng));
  });
  EXPECT_FALSE(tiny.ever_oscillating);
}

TEST(ControlPerformance, AFailSafeGapAndAModelTimeResetStartTheTimersAfresh) {
  ControlPerformanceMonitor m{twoMinuteSaturation()};
  // 1.5 min at the limit, then fail-safe for 5 min (held at the limit): nothing is reported.
  feed(m, 0.0, 1.5, [](double t) { return sample(t, 1.3, 1.2, 5.0); });
  Trace failsafe = feed(m, 1.5, 6.5, [](double t) {
    PerformanceSample s = sample(t, 1.3, 1.2, 5.0);
    s.applying = false;
    return s;
  });
  EXPECT_FALSE(failsafe.ever_saturated);
  EXPECT_FALSE(failsafe.last.evaluated);
  // Back in normal mode, the 2 min count from the return, not from before the gap.
  Trace back = feed(m, 6.5, 8.45, [](double t) { return sample(t, 1.3, 1.2, 5.0); });
  EXPECT_FALSE(back.ever_saturated);
  EXPECT_TRUE(feed(m, 8.45, 8.6, [](double t) { return sample(t, 1.3, 1.2, 5.0); }).last.saturated);
  // The plant restarts its model time: the standing level goes, the timer starts again.
  const PerformanceState restarted = m.update(sample(0.0, 1.3, 1.2, 5.0));
  EXPECT_TRUE(restarted.evaluated);
  EXPECT_FALSE(restarted.saturated);
  EXPECT_DOUBLE_EQ(restarted.saturated_for_min, 0.0);
  EXPECT_FALSE(feed(m, 0.01, 1.9, [](double t) { return sample(t, 1.3, 1.2, 5.0); }).ever_saturated);
  // The oscillation count does not survive a gap either.
  ControlPerformanceMonitor osc;
  auto cycle = [](double t) { return sample(t, kR0, kR0 + 0.02 * std::sin(2.0 * std::numbers::pi * t / 0.5)); };
  const Trace before_gap = feed(osc, 0.0, 2.6, cycle);
  EXPECT_FALSE(before_gap.ever_oscillating);
  EXPECT_EQ(before_gap.last.load_disturbances, 10);
  PerformanceSample gap = sample(2.6, kR0, kR0);
  gap.applying = false;
  osc.update(gap);
  const Trace resumed = feed(osc, 2.61, 4.0, cycle);
  EXPECT_FALSE(resumed.ever_oscillating);  // 10 + 5 half periods in the window, but only 5 since the gap
}

// The real loop: the nonlinear reactor at the design point, the setpoint stepped 1.117 -> 1.2 at
// t = 1 min and back at t = 11 min, 30 min in all.
Trace closedLoop(const ControllerConfig& config) {
  const VanDeVusseParams p;
  NonlinearReactorPlant plant(p, steadyState(p, p.d_s, p.caf_s));
  auto controller = makeController(config);
  controller->activate(p.d_s, kR0, plant.output());
  ControlPerformanceMonitor monitor;
  Trace run;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * kDt;
    const double r = (t >= 1.0 && t < 11.0) ? 1.2 : kR0;
    const double u = controller->update(r, plant.output(), kDt);
    PerformanceSample s = sample(t, r, plant.output(), u);
    s.u_min = config.limits.u_min;
    s.u_max = config.limits.u_max;
    run.last = monitor.update(s);
    run.ever_saturated |= run.last.saturated;
    run.ever_deviating |= run.last.deviating;
    if (run.last.oscillating && run.first_oscillating < 0.0) run.first_oscillating = t;
    run.ever_oscillating |= run.last.oscillating;
    plant.step(u, p.caf_s, kDt);
  }
  return run;
}

ControllerConfig hybrid(const std::string& switching = "", const std::string& phi = "") {
  ControllerConfig c;  // hybrid, derived IMC gains, D in [0, 5]
  if (!switching.empty()) c.set("switching", switching);
  if (!phi.empty()) c.set("phi", phi);
  return c;
}

TEST(ControlPerformance, AWellDampedClosedLoopRaisesNothing) {
  // A boundary layer wide enough for the sampled loop (phi = 0.5) settles both steps cleanly.
  const Trace run = closedLoop(hybrid("sat", "0.5"));
  EXPECT_FALSE(run.ever_saturated);
  EXPECT_FALSE(run.ever_deviating);
  EXPECT_FALSE(run.ever_oscillating) << run.last.load_disturbances;
  ControllerConfig imc;
  imc.algorithm = Algorithm::ImcPid;
  const Trace pid = closedLoop(imc);
  EXPECT_FALSE(pid.ever_saturated || pid.ever_deviating || pid.ever_oscillating);
}

TEST(ControlPerformance, AThinBoundaryLayerLimitCyclesAndIsReported) {
  // phi = 0.05 is too thin for the 0.01 min sample: a limit cycle of about 0.017 mol/L, 0.43 min.
  const Trace run = closedLoop(hybrid("sat", "0.05"));
  EXPECT_TRUE(run.ever_oscillating);
  EXPECT_TRUE(run.last.oscillating) << run.last.load_disturbances;
  EXPECT_FALSE(run.ever_deviating);
  EXPECT_FALSE(run.ever_saturated);
}

TEST(ControlPerformance, TheDefaultSignSwitchingHybridLimitCyclesToo) {
  // Measured: K sgn(S) with K = 0.1 holds a cycle of about 0.02 mol/L and 0.5 min around both
  // setpoints (docs/sliding-mode-design.md's benchmark shows its tail TV). That is a sustained
  // oscillation by any measure, so the monitor reports it; it is not a false alarm.
  const Trace run = closedLoop(hybrid());
  EXPECT_TRUE(run.last.oscillating) << run.last.load_disturbances;
  EXPECT_FALSE(run.ever_deviating);
  EXPECT_FALSE(run.ever_saturated);
}

}  // namespace
}  // namespace cstr
