// The CVODE RAII integrator against exact solutions, and the two plants built on it and on the
// exact ZOH discretisation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include "cstr/cvode_integrator.hpp"
#include "cstr/plant.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

TEST(CvodeIntegrator, ExponentialDecayToRequestedTolerance) {
  const double k = 1.7;
  for (const bool stiff : {true, false}) {
    CvodeOptions o;
    o.rtol = 1e-8;
    o.atol = 1e-14;
    o.stiff = stiff;
    CvodeIntegrator ode(
        1, [k](double, const double* y, double* ydot) { ydot[0] = -k * y[0]; }, {}, o);
    const double y0 = 2.0;
    ode.reset(0.0, &y0);
    for (double t = 0.5; t <= 5.0 + 1e-12; t += 0.5) {
      double y = 0.0;
      ode.integrateTo(t, &y);
      EXPECT_DOUBLE_EQ(ode.time(), t);  // the stop time keeps CVODE from stepping past
      const double exact = y0 * std::exp(-k * t);
      EXPECT_LT(std::abs(y - exact) / exact, 1e-6) << "t = " << t << (stiff ? " (BDF)" : " (Adams)");
    }
  }
}

TEST(CvodeIntegrator, LinearSystemMatchesTheMatrixExponential) {
  Eigen::Matrix2d a;
  a << -0.5, 2.0, -3.0, -4.0;  // eigenvalues -2.25 +- 1.71i: a decaying oscillation
  const Eigen::Vector2d x0(1.0, -0.5);
  const auto rhs = [a](double, const double* y, double* ydot) {
    ydot[0] = a(0, 0) * y[0] + a(0, 1) * y[1];
    ydot[1] = a(1, 0) * y[0] + a(1, 1) * y[1];
  };
  const auto jac = [a](double, const double*, double* j) {
    j[0] = a(0, 0);
    j[1] = a(0, 1);
    j[2] = a(1, 0);
    j[3] = a(1, 1);
  };
  for (const bool analytic_jacobian : {true, false}) {
    CvodeOptions o;
    o.atol = 1e-12;
    CvodeIntegrator ode(2, rhs, analytic_jacobian ? CvodeIntegrator::Jacobian(jac) : CvodeIntegrator::Jacobian{}, o);
    ode.reset(0.0, x0.data());
    for (const double t : {0.1, 0.7, 2.0, 4.0}) {
      Eigen::Vector2d y;
      ode.integrateTo(t, y.data());
      const Eigen::Vector2d exact = (a * t).exp() * x0;
      EXPECT_LT((y - exact).norm(), 1e-7 * (1.0 + exact.norm())) << "t = " << t;
    }
    const CvodeStats s = ode.stats();
    EXPECT_GT(s.steps, 10);
    EXPECT_GT(s.rhs_evals, s.steps);
    EXPECT_EQ(s.reinits, 1);
    if (analytic_jacobian) {
      EXPECT_GT(s.jac_evals, 0);
    }
  }
}

TEST(CvodeIntegrator, ResetRestartsFromANewState) {
  CvodeIntegrator ode(1, [](double, const double* y, double* ydot) { ydot[0] = -y[0]; });
  const double one = 1.0;
  ode.reset(0.0, &one);
  double y = 0.0;
  ode.integrateTo(1.0, &y);
  const double three = 3.0;
  ode.reset(1.0, &three);
  ode.integrateTo(2.0, &y);
  EXPECT_NEAR(y, 3.0 * std::exp(-1.0), 1e-7);
  EXPECT_EQ(ode.stats().reinits, 2);
  // A request at or before the current time returns the current state without integrating.
  double same = 0.0;
  ode.integrateTo(2.0, &same);
  EXPECT_DOUBLE_EQ(same, y);
}

TEST(CvodeIntegrator, IsMovable) {
  CvodeIntegrator a(1, [](double, const double* y, double* ydot) { ydot[0] = -y[0]; });
  const double one = 1.0;
  a.reset(0.0, &one);
  double y = 0.0;
  a.integrateTo(0.5, &y);
  CvodeIntegrator b(std::move(a));
  b.integrateTo(1.0, &y);
  EXPECT_NEAR(y, std::exp(-1.0), 1e-7);
  EXPECT_EQ(b.size(), 1U);
}

TEST(CvodeIntegrator, RefusesBadConstruction) {
  const auto rhs = [](double, const double*, double* ydot) { ydot[0] = 0.0; };
  EXPECT_THROW(CvodeIntegrator(0, rhs), ParameterError);
  EXPECT_THROW(CvodeIntegrator(1, CvodeIntegrator::Rhs{}), ParameterError);
  CvodeOptions o;
  o.rtol = -1.0;
  EXPECT_THROW(CvodeIntegrator(1, rhs, {}, o), ParameterError);
  o = {};
  o.max_steps = 0;
  EXPECT_THROW(CvodeIntegrator(1, rhs, {}, o), ParameterError);
  CvodeIntegrator ode(1, rhs);
  const double bad = std::nan("");
  EXPECT_THROW(ode.reset(0.0, &bad), ParameterError);
}

TEST(CvodeIntegrator, ErrorNamesTheFailingCall) {
  CvodeOptions o;
  o.max_steps = 1;
  CvodeIntegrator ode(
      1, [](double t, const double*, double* ydot) { ydot[0] = std::sin(50.0 * t); }, {}, o);
  const double y0 = 0.0;
  ode.reset(0.0, &y0);
  double y = 0.0;
  try {
    ode.integrateTo(100.0, &y);
    FAIL() << "one step cannot cover 100 periods";
  } catch (const CvodeError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("CVode ", 0), 0U) << msg;
    EXPECT_NE(msg.find("CV_TOO_MUCH_WORK"), std::string::npos) << msg;
    EXPECT_EQ(e.flag(), -1);  // CV_TOO_MUCH_WORK
  }
}

TEST(CvodeIntegrator, ThrowingRightHandSideBecomesCvodeError) {
  CvodeIntegrator ode(1, [](double t, const double*, double* ydot) {
    if (t > 0.5) throw std::runtime_error("model blew up");
    ydot[0] = 1.0;
  });
  const double y0 = 0.0;
  ode.reset(0.0, &y0);
  double y = 0.0;
  try {
    ode.integrateTo(1.0, &y);
    FAIL() << "the exception from the right-hand side was swallowed";
  } catch (const CvodeError& e) {
    EXPECT_NE(std::string(e.what()).find("CVode"), std::string::npos) << e.what();
    EXPECT_LT(e.flag(), 0);
  }
}

const VanDeVusseParams kParams{};

TEST(NonlinearReactorPlant, StaysAtTheSteadyState) {
  const ReactorState xs = steadyState(kParams, 4.0 / 7.0, 10.0);
  NonlinearReactorPlant plant(kParams, xs);
  for (int k = 0; k < 100; ++k) plant.step(4.0 / 7.0, 10.0, 0.1);
  EXPECT_NEAR(plant.time(), 10.0, 1e-12);
  EXPECT_LT(std::abs(plant.state().ca - xs.ca), 1e-9);
  EXPECT_LT(std::abs(plant.output() - xs.cb), 1e-9);
  // Constant input: one restart at the first sample, not one per sample.
  EXPECT_EQ(plant.stats().reinits, 1);
}

TEST(NonlinearReactorPlant, ReachesTheNewSteadyStateAfterAnInputStep) {
  NonlinearReactorPlant plant(kParams, steadyState(kParams, 4.0 / 7.0, 10.0));
  for (int k = 0; k < 300; ++k) plant.step(1.0, 10.0, 0.1);  // 30 min >> 1/|lambda_min| = 0.45 min
  const ReactorState target = steadyState(kParams, 1.0, 10.0);
  EXPECT_NEAR(plant.state().ca, target.ca, 1e-7);
  EXPECT_NEAR(plant.output(), target.cb, 1e-7);
}

// Nonlinear minus linear C_B deviation after a step delta in D held for 3 min.
double linearisationError(double delta) {
  const OperatingPoint op = operatingPoint(kParams, kParams.d_s, kParams.caf_s);
  NonlinearReactorPlant nl(kParams, op.x);
  LinearPlant lin(linearize(kParams, op));
  double worst = 0.0;
  for (int k = 0; k < 300; ++k) {
    nl.step(op.d + delta, op.caf, 0.01);
    lin.step(delta, 0.0, 0.01);
    worst = std::max(worst, std::abs((nl.output() - op.x.cb) - lin.output()));
  }
  return worst;
}

TEST(NonlinearReactorPlant, AgreesWithTheLinearPlantToSecondOrder) {
  const double e1 = linearisationError(0.01);
  const double e2 = linearisationError(0.02);
  // The response itself is O(delta) (Kp delta ~ 0.006 mol/L); the mismatch is O(delta^2).
  EXPECT_LT(e1, 0.05 * 0.5848 * 0.01);
  EXPECT_LT(e1 / (0.01 * 0.01), 10.0);
  EXPECT_NEAR(e2 / e1, 4.0, 0.4);
  const double em = linearisationError(-0.01);
  EXPECT_NEAR(em / e1, 1.0, 0.15);
}

TEST(NonlinearReactorPlant, RefusesUnphysicalInputs) {
  NonlinearReactorPlant plant(kParams, steadyState(kParams, 4.0 / 7.0, 10.0));
  EXPECT_THROW(plant.step(-0.1, 10.0, 0.1), ParameterError);
  EXPECT_THROW(plant.step(0.5, -1.0, 0.1), ParameterError);
  EXPECT_THROW(plant.step(std::nan(""), 10.0, 0.1), ParameterError);
  EXPECT_THROW(plant.step(0.5, 10.0, 0.0), ParameterError);
  EXPECT_DOUBLE_EQ(plant.time(), 0.0);  // nothing was integrated
  EXPECT_THROW(NonlinearReactorPlant(kParams, ReactorState{-1.0, 0.0}), ParameterError);
}

TEST(LinearPlant, ExactZohDiscretisation) {
  const OperatingPoint op = operatingPoint(kParams, kParams.d_s, kParams.caf_s);
  const StateSpace ss = linearize(kParams, op);
  LinearPlant plant(ss);
  const double u = 0.05, dcaf = 0.2;
  for (int k = 0; k < 50; ++k) plant.step(u, dcaf, 0.02);
  // x(t) = A^-1 (exp(A t) - I) B w for a constant input from x = 0.
  const Eigen::Vector2d w(u, dcaf);
  const Eigen::Vector2d exact = ss.A.inverse() * ((ss.A * 1.0).exp() - Eigen::Matrix2d::Identity()) * ss.B * w;
  EXPECT_NEAR(plant.time(), 1.0, 1e-12);
  EXPECT_NEAR(plant.state().ca, exact(0), 1e-12);
  EXPECT_NEAR(plant.output(), exact(1), 1e-12);
  // The final value is the DC gain of both channels.
  for (int k = 0; k < 2000; ++k) plant.step(u, dcaf, 0.02);
  const Eigen::Vector2d dc = -ss.A.inverse() * ss.B * w;
  EXPECT_NEAR(plant.output(), dc(1), 1e-12);
  EXPECT_NEAR(dc(1), transferFunction(ss, 0).dcGain() * u + transferFunction(ss, 1).dcGain() * dcaf, 1e-12);
}

}  // namespace
}  // namespace cstr
