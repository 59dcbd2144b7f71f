// Step-response metrics against responses whose metrics are known in closed form.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "cstr/metrics.hpp"

namespace cstr {
namespace {

struct Sampled {
  std::vector<double> t, y, r, u;
};

Sampled sample(const std::function<double(double)>& y, double t_end, double dt, double r = 1.0, double t0 = 0.0) {
  Sampled s;
  const auto n = static_cast<long>(std::llround((t_end - t0) / dt));
  for (long k = 0; k <= n; ++k) {
    const double t = t0 + static_cast<double>(k) * dt;
    s.t.push_back(t);
    s.y.push_back(y(t));
    s.r.push_back(r);
    s.u.push_back(0.0);
  }
  return s;
}

StepMetrics metricsOf(const Sampled& s, const StepWindow& w = {}) { return stepMetrics(s.t, s.y, s.r, s.u, w); }

TEST(StepMetrics, FirstOrderResponse) {
  const double tau = 0.8;
  const Sampled s = sample([tau](double t) { return 1.0 - std::exp(-t / tau); }, 40.0 * tau, 1e-3);
  const StepMetrics m = metricsOf(s);
  EXPECT_NEAR(m.rise_time, tau * std::log(9.0), 1e-3);       // t90 - t10 = tau (ln 10 - ln 10/9)
  EXPECT_NEAR(m.settling_time, tau * std::log(50.0), 1e-3);  // |e| = 0.02 at tau ln 50
  EXPECT_DOUBLE_EQ(m.overshoot_pct, 0.0);
  EXPECT_DOUBLE_EQ(m.undershoot_pct, 0.0);
  EXPECT_NEAR(m.iae, tau, 1e-6);         // int exp(-t/tau)
  EXPECT_NEAR(m.ise, tau / 2.0, 1e-6);   // int exp(-2t/tau)
  EXPECT_NEAR(m.itae, tau * tau, 1e-6);  // int t exp(-t/tau)
  // No overshoot, so no peak: not the end of the window, nor the first sample at 1.0 in doubles.
  EXPECT_TRUE(std::isnan(m.peak_time)) << m.peak_time;
}

TEST(StepMetrics, CoarseSamplingStillInterpolatesCrossings) {
  const double tau = 1.0;
  const Sampled s = sample([tau](double t) { return 1.0 - std::exp(-t / tau); }, 30.0, 0.05);
  const StepMetrics m = metricsOf(s);
  EXPECT_NEAR(m.rise_time, std::log(9.0), 5e-3);
  EXPECT_NEAR(m.settling_time, std::log(50.0), 5e-3);
}

TEST(StepMetrics, SecondOrderUnderdampedOvershoot) {
  const double zeta = 0.3, wn = 2.0;
  const double wd = wn * std::sqrt(1.0 - zeta * zeta);
  const auto y = [=](double t) {
    return 1.0 - std::exp(-zeta * wn * t) * (std::cos(wd * t) + zeta / std::sqrt(1.0 - zeta * zeta) * std::sin(wd * t));
  };
  const Sampled s = sample(y, 40.0, 1e-3);
  const StepMetrics m = metricsOf(s);
  const double overshoot = 100.0 * std::exp(-zeta * std::numbers::pi / std::sqrt(1.0 - zeta * zeta));
  EXPECT_NEAR(m.overshoot_pct, overshoot, 1e-4);  // 37.23 %
  EXPECT_NEAR(m.peak_time, std::numbers::pi / wd, 1e-3);
  // Settling: the last time |y - 1| > 0.02, found by a fine scan of the analytic response.
  double t_settle = 40.0;
  while (std::abs(y(t_settle) - 1.0) <= 0.02) t_settle -= 1e-3;
  for (double lo = t_settle, hi = t_settle + 1e-3; hi - lo > 1e-9;) {
    const double mid = 0.5 * (lo + hi);
    (std::abs(y(mid) - 1.0) > 0.02 ? lo : hi) = mid;
    t_settle = lo;
  }
  EXPECT_NEAR(m.settling_time, t_settle, 1e-3);
  // Classic estimate 4 / (zeta wn) within an envelope factor.
  EXPECT_GT(m.settling_time, 0.6 * 4.0 / (zeta * wn));
  EXPECT_LT(m.settling_time, 1.2 * 4.0 / (zeta * wn));
}

TEST(StepMetrics, DownwardStepWithOffsetAndDelay) {
  // From 2.0 down to 1.5 at t0 = 3: the same first-order shape, mirrored and shifted.
  const double tau = 0.5, t0 = 3.0;
  Sampled s = sample([&](double t) { return t < t0 ? 2.0 : 1.5 + 0.5 * std::exp(-(t - t0) / tau); }, 30.0, 1e-3, 1.5);
  // Samples before t0 must be ignored, whatever they hold.
  for (std::size_t k = 0; s.t[k] < t0 - 1e-9; ++k) {
    s.y[k] = 100.0;
    s.u[k] = -50.0;
  }
  const StepMetrics m = metricsOf(s, {t0, 2.0, 1.5});
  EXPECT_NEAR(m.rise_time, tau * std::log(9.0), 1e-3);
  EXPECT_NEAR(m.settling_time, tau * std::log(50.0), 1e-3);
  EXPECT_DOUBLE_EQ(m.overshoot_pct, 0.0);
  EXPECT_NEAR(m.iae, 0.5 * tau, 1e-6);
  EXPECT_NEAR(m.ise, 0.25 * tau / 2.0, 1e-6);
  EXPECT_DOUBLE_EQ(m.u_min, 0.0);
}

TEST(StepMetrics, InverseResponseUndershoot) {
  // y = 1 - (1 + 2t) exp(-t): y' = (2t - 1) exp(-t), so it first moves against the step, down to
  // y(0.5) = 1 - 2 exp(-0.5) = -0.213, as C_B does after a step in D (the RHP zero).
  const Sampled s = sample([](double t) { return 1.0 - (1.0 + 2.0 * t) * std::exp(-t); }, 40.0, 1e-3);
  const StepMetrics m = metricsOf(s);
  EXPECT_NEAR(m.undershoot_pct, 100.0 * (2.0 * std::exp(-0.5) - 1.0), 1e-4);
  EXPECT_DOUBLE_EQ(m.overshoot_pct, 0.0);
}

TEST(StepMetrics, InputUsage) {
  const std::vector<double> t{0.0, 1.0, 2.0, 3.0, 4.0};
  const std::vector<double> y{0.0, 0.5, 0.9, 1.0, 1.0};
  const std::vector<double> r(5, 1.0);
  const std::vector<double> u{0.0, 1.0, 0.5, 2.0, 2.0};
  const StepMetrics m = stepMetrics(t, y, r, u, {});
  EXPECT_DOUBLE_EQ(m.u_total_variation, 1.0 + 0.5 + 1.5 + 0.0);
  EXPECT_DOUBLE_EQ(m.u_min, 0.0);
  EXPECT_DOUBLE_EQ(m.u_max, 2.0);
  // Trapezoidal IAE of e = 1, 0.5, 0.1, 0, 0.
  EXPECT_NEAR(m.iae, 0.5 * (1.0 + 0.5) + 0.5 * (0.5 + 0.1) + 0.5 * 0.1, 1e-15);
}

TEST(StepMetrics, NeverSettlingOrRisingIsNaN) {
  // Sustained oscillation around the setpoint: never settles.
  const Sampled osc = sample([](double t) { return 1.0 - std::cos(3.0 * t); }, 20.0, 1e-3);
  EXPECT_TRUE(std::isnan(metricsOf(osc).settling_time));
  // Slow ramp that reaches only 50 %: no rise time, no settling.
  const Sampled slow = sample([](double t) { return 0.05 * t; }, 10.0, 1e-2);
  const StepMetrics m = metricsOf(slow);
  EXPECT_TRUE(std::isnan(m.rise_time));
  EXPECT_TRUE(std::isnan(m.settling_time));
  EXPECT_TRUE(std::isnan(m.peak_time));
  // Beyond the setpoint and still rising at the last sample: no peak within the window either.
  const Sampled past = sample([](double t) { return 0.2 * t; }, 10.0, 1e-2);
  EXPECT_GT(metricsOf(past).overshoot_pct, 0.0);
  EXPECT_TRUE(std::isnan(metricsOf(past).peak_time));
  // Already at the setpoint and staying in the band: settled at once.
  const Sampled at = sample([](double) { return 0.995; }, 5.0, 0.1);
  EXPECT_DOUBLE_EQ(metricsOf(at, {0.0, 0.0, 1.0}).settling_time, 0.0);
}

TEST(StepMetrics, RefusesMalformedInput) {
  const std::vector<double> t{0.0, 1.0}, y{0.0, 1.0}, r{1.0, 1.0}, u{0.0, 0.0}, short_u{0.0};
  EXPECT_THROW((void)stepMetrics(t, y, r, short_u, {}), std::invalid_argument);
  EXPECT_THROW((void)stepMetrics(t, y, r, u, {0.0, 1.0, 1.0}), std::invalid_argument);  // zero step
  EXPECT_THROW((void)stepMetrics(t, y, r, u, {5.0, 0.0, 1.0}), std::invalid_argument);  // nothing after t0
}

TEST(DisturbanceMetrics, PeakDeviationAndRecovery) {
  // Regulatory response at r = 2: e = 0.3 t exp(1 - t) peaks at t - t0 = 1 with 0.3 (15 % of r).
  const double t0 = 1.0;
  Sampled s =
      sample([&](double t) { return t < t0 ? 2.0 : 2.0 - 0.3 * (t - t0) * std::exp(1.0 - (t - t0)); }, 30.0, 1e-3, 2.0);
  const StepMetrics m = disturbanceMetrics(s.t, s.y, s.r, s.u, t0);
  EXPECT_TRUE(std::isnan(m.rise_time));
  EXPECT_NEAR(m.overshoot_pct, 15.0, 1e-4);
  EXPECT_NEAR(m.peak_time, 1.0, 1e-3);
  EXPECT_NEAR(m.iae, 0.3 * std::exp(1.0), 1e-5);  // int x e^(1-x) dx = e
  // Back inside 2 % of r (0.04) after the peak: x e^(1 - x) = 0.04/0.3, solved by bisection.
  double lo = 1.0, hi = 20.0;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (0.3 * mid * std::exp(1.0 - mid) > 0.04 ? lo : hi) = mid;
  }
  EXPECT_NEAR(m.settling_time, lo, 2e-3);
}

}  // namespace
}  // namespace cstr
