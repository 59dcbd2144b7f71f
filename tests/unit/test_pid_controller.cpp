// Parallel-form PID (paper eq. 30): each term, the derivative filter and kick, saturation,
// anti-windup, bumpless activation/tracking and live retuning.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cstr/pid_controller.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

PidParameters params(double kp, double ki, double kd, InputLimits lim = InputLimits::unbounded(),
                     AntiWindup aw = AntiWindup::Clamping) {
  PidParameters p;
  p.gains = {kp, ki, kd};
  p.limits = lim;
  p.anti_windup = aw;
  return p;
}

TEST(Pid, ProportionalOnly) {
  PidController pid(params(2.0, 0.0, 0.0));
  EXPECT_DOUBLE_EQ(pid.update(1.5, 1.2, 0.01), 2.0 * 0.3);
  EXPECT_DOUBLE_EQ(pid.update(1.0, 1.2, 0.01), 2.0 * -0.2);
  EXPECT_EQ(pid.algorithm(), "pid");
}

TEST(Pid, IntegralAccumulatesKiTimesErrorTimesDt) {
  PidController pid(params(0.0, 0.5, 0.0));
  const double e = 0.2, dt = 0.1;
  double u = 0.0;
  for (int k = 1; k <= 50; ++k) {
    u = pid.update(e, 0.0, dt);
    EXPECT_NEAR(u, k * 0.5 * e * dt, 1e-12) << "sample " << k;
  }
  EXPECT_NEAR(pid.integral(), 50 * 0.5 * e * dt, 1e-12);
  // A negative error integrates back down.
  for (int k = 0; k < 20; ++k) u = pid.update(0.0, e, dt);
  EXPECT_NEAR(u, 30 * 0.5 * e * dt, 1e-12);
}

TEST(Pid, DerivativeKickOnErrorForASetpointStep) {
  const double kd = 0.5, dt = 0.01, step = 0.3;
  PidController pid(params(0.0, 0.0, kd));
  EXPECT_DOUBLE_EQ(pid.update(1.0, 1.0, dt), 0.0);
  EXPECT_NEAR(pid.update(1.0 + step, 1.0, dt), kd * step / dt, 1e-9);  // 15 1/min for one sample
  EXPECT_NEAR(pid.update(1.0 + step, 1.0, dt), 0.0, 1e-12);
}

TEST(Pid, NoKickWithDerivativeOnMeasurement) {
  const double kd = 0.5, dt = 0.01;
  PidParameters p = params(0.0, 0.0, kd);
  p.derivative_on = DerivativeOn::Measurement;
  PidController pid(p);
  EXPECT_DOUBLE_EQ(pid.update(1.0, 1.0, dt), 0.0);
  EXPECT_DOUBLE_EQ(pid.update(1.3, 1.0, dt), 0.0);
  // It still acts on the measurement, with the sign of -dy/dt.
  EXPECT_NEAR(pid.update(1.3, 1.02, dt), -kd * 0.02 / dt, 1e-9);
}

TEST(Pid, DerivativeFilterReducesTheKick) {
  const double kd = 0.5, dt = 0.01, n = 10.0;
  PidParameters p = params(0.0, 0.0, kd);
  p.derivative_filter_n = n;
  PidController pid(p);
  (void)pid.update(0.0, 0.0, dt);
  // Backward Euler of Kd N s / (s + N): first sample Kd N delta / (1 + N dt), then decays by 1/(1 + N dt).
  const double kick = pid.update(1.0, 0.0, dt);
  EXPECT_NEAR(kick, kd * n / (1.0 + n * dt), 1e-12);
  EXPECT_LT(kick, kd * 1.0 / dt / 10.0);  // ten times smaller than unfiltered here
  EXPECT_NEAR(pid.update(1.0, 0.0, dt), kick / (1.0 + n * dt), 1e-12);
}

TEST(Pid, SaturationClamps) {
  PidController pid(params(10.0, 0.0, 0.0, {0.0, 1.0}));
  EXPECT_DOUBLE_EQ(pid.update(1.0, 0.0, 0.01), 1.0);
  EXPECT_DOUBLE_EQ(pid.update(0.0, 1.0, 0.01), 0.0);
  EXPECT_DOUBLE_EQ(pid.update(0.05, 0.0, 0.01), 0.5);
}

// Drive into the upper limit for t_sat with e = +1, then reverse the error to e_rev and count the
// samples until the output leaves the limit.
int samplesToLeaveSaturation(AntiWindup aw, double t_sat = 10.0, double e_rev = -0.2) {
  const double dt = 0.1;
  PidController pid(params(1.0, 1.0, 0.0, {0.0, 1.0}, aw));
  for (long k = 0; k < std::lround(t_sat / dt); ++k) EXPECT_DOUBLE_EQ(pid.update(1.0, 0.0, dt), 1.0);
  for (int k = 1; k <= 10000; ++k)
    if (pid.update(0.0, -e_rev, dt) < 1.0 - 1e-9) return k;
  return -1;
}

TEST(Pid, ClampingAntiWindupRecoversWithinAFewSamples) {
  const int clamp = samplesToLeaveSaturation(AntiWindup::Clamping);
  const int none = samplesToLeaveSaturation(AntiWindup::None);
  EXPECT_GE(clamp, 1);
  EXPECT_LE(clamp, 3);
  // Without anti-windup the integrator reaches 10: unwinding to u < 1 takes (10 - 0.2 - 1)/(Ki |e| dt).
  EXPECT_GT(none, 100 * clamp);
  EXPECT_NEAR(none, (10.0 - 0.2 - 1.0) / (0.2 * 0.1), 3.0);
}

TEST(Pid, WindupGrowsWithTheSaturationTimeOnlyWithoutAntiWindup) {
  EXPECT_EQ(samplesToLeaveSaturation(AntiWindup::Clamping, 5.0), samplesToLeaveSaturation(AntiWindup::Clamping, 20.0));
  EXPECT_GT(samplesToLeaveSaturation(AntiWindup::None, 20.0), samplesToLeaveSaturation(AntiWindup::None, 5.0) + 500);
}

TEST(Pid, BackCalculationRecoversFasterThanNone) {
  const int back = samplesToLeaveSaturation(AntiWindup::BackCalculation);
  const int none = samplesToLeaveSaturation(AntiWindup::None);
  EXPECT_GE(back, 1);
  // While saturated, back-calculation settles where Ki e = (u_unsat - u_max) / Tt, i.e. u_unsat = 2
  // and integral = 1: the reversed error brings u below the limit at once.
  EXPECT_LE(back, 3);
  EXPECT_GT(none, 100 * back);
}

TEST(Pid, BackCalculationNeedsATrackingTime) {
  EXPECT_THROW(PidController(params(1.0, 0.0, 0.0, {0.0, 1.0}, AntiWindup::BackCalculation)), ParameterError);
  PidParameters p = params(1.0, 0.0, 0.0, {0.0, 1.0}, AntiWindup::BackCalculation);
  p.tracking_time = 0.5;
  EXPECT_NO_THROW(PidController{p});
}

TEST(Pid, ActivateIsBumpless) {
  const double kp = 1.3, ki = 0.8, kd = 0.2, dt = 0.01;
  PidController pid(params(kp, ki, kd));
  // Some history that activate() must override.
  for (int k = 0; k < 10; ++k) (void)pid.update(2.0, 0.1 * k, dt);
  const double u0 = 0.57, r = 1.2, y = 1.1;
  pid.activate(u0, r, y);
  EXPECT_NEAR(pid.update(r, y, dt), u0 + ki * (r - y) * dt, 1e-12);
}

TEST(Pid, ActivateIsBumplessWithDerivativeOnMeasurementAndFilter) {
  const double ki = 0.8, dt = 0.01;
  PidParameters p = params(1.3, ki, 0.2);
  p.derivative_on = DerivativeOn::Measurement;
  p.derivative_filter_n = 20.0;
  PidController pid(p);
  for (int k = 0; k < 10; ++k) (void)pid.update(2.0, 0.1 * k, dt);
  pid.activate(0.57, 1.2, 1.1);
  EXPECT_NEAR(pid.update(1.2, 1.1, dt), 0.57 + ki * 0.1 * dt, 1e-12);
}

TEST(Pid, TrackThenUpdateIsWithinOneNormalStep) {
  const double kp = 1.3, ki = 0.8, kd = 0.2, dt = 0.01;
  PidController pid(params(kp, ki, kd, {0.0, 5.0}));
  const double r = 1.2;
  double u_applied = 0.0, y = 1.0, y_prev = 1.0;
  for (int k = 0; k < 500; ++k) {
    u_applied = 0.6 + 0.3 * std::sin(0.05 * k);  // someone else's input
    y = 1.0 + 0.1 * std::sin(0.02 * k);
    pid.track(u_applied, r, y, dt);
    // The integrator is back-solved so that P + I + D equals the applied input.
    const double d = -kd * (y - y_prev) / dt;
    EXPECT_NEAR(pid.integral(), u_applied - kp * (r - y) - d, 1e-12) << "sample " << k;
    y_prev = y;
  }
  // Measurement settles while still in standby.
  for (int k = 0; k < 3; ++k) pid.track(u_applied, r, y, dt);
  // One normal step with r, y unchanged is Ki e dt: no jump to a stale integrator.
  EXPECT_NEAR(pid.update(r, y, dt), u_applied + ki * (r - y) * dt, 1e-12);
}

TEST(Pid, TrackFollowsTheAppliedInputWhileMeasurementMoves) {
  const double kp = 1.3, ki = 0.8, kd = 0.2, dt = 0.01;
  PidController pid(params(kp, ki, kd, {0.0, 5.0}));
  const double r = 1.2;
  double y_prev = 1.0;
  for (int k = 0; k < 500; ++k) {
    const double y = 1.0 + 0.1 * std::sin(0.02 * k);
    pid.track(0.6, r, y, dt);
    y_prev = y;
  }
  // Next sample with a moving measurement: P, I and D of the new error around the tracked input.
  const double y = 1.0 + 0.1 * std::sin(0.02 * 500);
  const double y_prev2 = 1.0 + 0.1 * std::sin(0.02 * 498);
  // u = u_applied + Kp (e - e_prev) + Ki e dt + (D - D_prev): the derivative term changes by its
  // second difference only, because the tracked integrator already holds D_prev.
  const double expected_jump = -kp * (y - y_prev) + ki * (r - y) * dt - kd * ((y - y_prev) - (y_prev - y_prev2)) / dt;
  EXPECT_NEAR(pid.update(r, y, dt), 0.6 + expected_jump, 1e-9);
  EXPECT_LT(std::abs(expected_jump), 0.01);  // small against u ~ 0.6
}

TEST(Pid, AlignContinuesFromTheAppliedInput) {
  const double ki = 0.8, dt = 0.01, r = 1.2, y = 1.1;
  PidController pid(params(1.3, ki, 0.2, {0.0, 5.0}));
  pid.align(3.0);  // before any update: nothing to shift
  EXPECT_DOUBLE_EQ(pid.integral(), 0.0);
  for (int k = 0; k < 5; ++k) (void)pid.update(r, y, dt);
  // The plant held 0.4 instead of our answer: continue from 0.4 by the law's own step.
  pid.align(0.4);
  EXPECT_NEAR(pid.update(r, y, dt), 0.4 + ki * (r - y) * dt, 1e-12);
}

TEST(Pid, AlignToItsOwnAnswerChangesNothing) {
  PidController pid(params(1.3, 0.8, 0.2, {0.0, 5.0}));
  PidController twin(params(1.3, 0.8, 0.2, {0.0, 5.0}));
  for (int k = 0; k < 20; ++k) {
    const double y = 1.0 + 0.01 * k;
    const double u = pid.update(1.2, y, 0.01);
    (void)twin.update(1.2, y, 0.01);
    pid.align(u);
  }
  EXPECT_DOUBLE_EQ(pid.integral(), twin.integral());
  EXPECT_DOUBLE_EQ(pid.update(1.2, 1.15, 0.01), twin.update(1.2, 1.15, 0.01));
}

TEST(Pid, SetParameterKeepsTheOutputContinuous) {
  const double dt = 0.01, r = 1.2;
  PidController a(params(1.3, 0.8, 0.2));
  PidController b(params(1.3, 0.8, 0.2));
  PidController c(params(1.3, 0.8, 0.2));
  double y = 0.0;
  for (int k = 0; k < 100; ++k) {
    y = 1.0 + 0.001 * k;
    (void)a.update(r, y, dt);
    (void)b.update(r, y, dt);
    (void)c.update(r, y, dt);
  }
  a.setParameter("kp", 3.0);
  c.setParameter("ki", 2.0);
  EXPECT_DOUBLE_EQ(a.pidParameters().gains.kp, 3.0);
  EXPECT_DOUBLE_EQ(c.pidParameters().gains.ki, 2.0);
  // Same r, y: the retuned controller's next output equals the untouched one's, although a jump
  // of (3.0 - 1.3) e = 0.17 would follow if the integrator did not absorb the change.
  const double e = r - y;
  const double ub = b.update(r, y, dt);
  EXPECT_NEAR(a.update(r, y, dt), ub, 1e-12);
  // A new Ki changes only the next integration step.
  EXPECT_NEAR(c.update(r, y, dt), ub + (2.0 - 0.8) * e * dt, 1e-12);
}

TEST(Pid, SetParameterRefusesAndLeavesParametersUnchanged) {
  PidController pid(params(1.3, 0.8, 0.2, {0.0, 5.0}));
  PidController twin(params(1.3, 0.8, 0.2, {0.0, 5.0}));
  for (int k = 0; k < 10; ++k) {
    (void)pid.update(1.2, 1.0, 0.01);
    (void)twin.update(1.2, 1.0, 0.01);
  }
  const auto before = pid.parameters();
  try {
    pid.setParameter("kq", 1.0);
    FAIL() << "unknown key accepted";
  } catch (const ParameterError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("kq"), std::string::npos) << msg;
    EXPECT_NE(msg.find("kp, ki, kd"), std::string::npos) << msg;
  }
  EXPECT_THROW(pid.setParameter("kd", -0.1), ParameterError);
  EXPECT_THROW(pid.setParameter("ki", std::nan("")), ParameterError);
  EXPECT_THROW(pid.setParameter("u_max", -10.0), ParameterError);  // below u_min
  EXPECT_THROW(pid.setParameter("u_min", 5.0), ParameterError);    // not below u_max
  EXPECT_EQ(pid.parameters(), before);
  EXPECT_DOUBLE_EQ(pid.update(1.2, 1.05, 0.01), twin.update(1.2, 1.05, 0.01));
}

TEST(Pid, ParametersReportTheGains) {
  PidController pid(params(1.3, 0.8, 0.2, {0.0, 5.0}));
  const auto ps = pid.parameters();
  ASSERT_GE(ps.size(), 5U);
  EXPECT_EQ(ps[0].first, "kp");
  EXPECT_DOUBLE_EQ(ps[0].second, 1.3);
  EXPECT_EQ(ps[1].first, "ki");
  EXPECT_DOUBLE_EQ(ps[1].second, 0.8);
  EXPECT_EQ(ps[2].first, "kd");
  EXPECT_DOUBLE_EQ(ps[2].second, 0.2);
}

TEST(Pid, ResetForgetsHistory) {
  PidController pid(params(1.0, 1.0, 0.5));
  for (int k = 0; k < 100; ++k) (void)pid.update(1.0, 0.0, 0.01);
  pid.reset();
  EXPECT_DOUBLE_EQ(pid.integral(), 0.0);
  // No kick either: the first sample after reset has no previous one.
  EXPECT_NEAR(pid.update(1.0, 0.0, 0.01), 1.0 + 0.01, 1e-12);
}

TEST(Pid, RefusesBadConstructionAndDt) {
  EXPECT_THROW(PidController(params(-1.0, 0.0, 0.0)), ParameterError);
  EXPECT_THROW(PidController(params(1.0, 0.0, 0.0, {1.0, 1.0})), ParameterError);
  PidController pid(params(1.0, 0.0, 0.0));
  EXPECT_THROW((void)pid.update(1.0, 0.0, 0.0), ParameterError);
  EXPECT_THROW(pid.track(0.0, 1.0, 0.0, -0.01), ParameterError);
}

}  // namespace
}  // namespace cstr
