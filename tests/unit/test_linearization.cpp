// Jacobian linearisation (paper eq. 13-17) and the transfer functions that follow (eq. 18-24).
// The analytic matrices are checked against central differences of the nonlinear right-hand
// side, and the numbers against those the paper prints (with its typos corrected, see
// PAPER_NOTES.md items 5-8).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <complex>
#include <utility>

#include <Eigen/Dense>

#include "cstr/linearization.hpp"

namespace cstr {
namespace {

const VanDeVusseParams kParams{};

StateSpace paperModel() { return linearize(kParams, operatingPoint(kParams, kParams.d_s, kParams.caf_s)); }

// d f / d z by central differences, z one of (C_A, C_B, D, C_Af).
Eigen::Matrix<double, 2, 4> numericalJacobian(const ReactorState& x, double d, double caf) {
  Eigen::Matrix<double, 2, 4> j;
  const double h = 1e-5;
  for (int k = 0; k < 4; ++k) {
    std::array<double, 4> zp{x.ca, x.cb, d, caf};
    std::array<double, 4> zm = zp;
    zp[static_cast<std::size_t>(k)] += h;
    zm[static_cast<std::size_t>(k)] -= h;
    const ReactorState fp = reactorDerivatives(kParams, {zp[0], zp[1]}, zp[2], zp[3]);
    const ReactorState fm = reactorDerivatives(kParams, {zm[0], zm[1]}, zm[2], zm[3]);
    j(0, k) = (fp.ca - fm.ca) / (2.0 * h);
    j(1, k) = (fp.cb - fm.cb) / (2.0 * h);
  }
  return j;
}

struct Point {
  double ca, cb, d, caf;
};

class JacobianAtPoint : public ::testing::TestWithParam<Point> {};

TEST_P(JacobianAtPoint, ReactorJacobianMatchesFiniteDifferences) {
  const Point p = GetParam();
  const auto num = numericalJacobian({p.ca, p.cb}, p.d, p.caf);
  const auto j = reactorJacobian(kParams, {p.ca, p.cb}, p.d);
  EXPECT_NEAR(j[0], num(0, 0), 1e-6);
  EXPECT_NEAR(j[1], num(0, 1), 1e-6);
  EXPECT_NEAR(j[2], num(1, 0), 1e-6);
  EXPECT_NEAR(j[3], num(1, 1), 1e-6);
}

INSTANTIATE_TEST_SUITE_P(SeveralStates, JacobianAtPoint,
                         ::testing::Values(Point{3.0, 52.5 / 47.0, 4.0 / 7.0, 10.0}, Point{1.0, 2.0, 0.2, 5.0},
                                           Point{7.5, 0.3, 3.0, 12.0}, Point{0.0, 0.0, 0.0, 0.0}));

class LinearizeAtSteadyState : public ::testing::TestWithParam<std::pair<double, double>> {};

TEST_P(LinearizeAtSteadyState, AAndBMatchFiniteDifferences) {
  const auto [d, caf] = GetParam();
  const OperatingPoint op = operatingPoint(kParams, d, caf);
  const StateSpace ss = linearize(kParams, op);
  const auto num = numericalJacobian(op.x, d, caf);
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 2; ++c) {
      EXPECT_NEAR(ss.A(r, c), num(r, c), 1e-6) << "A(" << r << "," << c << ")";
      EXPECT_NEAR(ss.B(r, c), num(r, c + 2), 1e-6) << "B(" << r << "," << c << ")";
    }
  }
  EXPECT_EQ(ss.C, Eigen::RowVector2d(0.0, 1.0));
  EXPECT_EQ(ss.D, Eigen::RowVector2d(0.0, 0.0));
}

INSTANTIATE_TEST_SUITE_P(SeveralInputs, LinearizeAtSteadyState,
                         ::testing::Values(std::pair{4.0 / 7.0, 10.0}, std::pair{1.2921, 10.0}, std::pair{0.3, 8.0},
                                           std::pair{2.5, 11.0}));

TEST(Linearize, PaperNumbers) {
  const StateSpace ss = paperModel();
  // Paper eq. 17 (A21 is dF2/dC_A = k1, mislabelled in the paper).
  EXPECT_NEAR(ss.A(0, 0), -2.4048, 5e-5);
  EXPECT_NEAR(ss.A(0, 1), 0.0, 1e-15);
  EXPECT_NEAR(ss.A(1, 0), 0.8333, 5e-5);
  EXPECT_NEAR(ss.A(1, 1), -2.2381, 5e-5);
  EXPECT_NEAR(ss.B(0, 0), 7.0, 1e-12);  // C_Af - C_A = 10 - 3
  EXPECT_NEAR(ss.B(0, 1), 0.5714, 5e-5);
  EXPECT_NEAR(ss.B(1, 0), -1.117, 5e-4);  // the paper rounds -1.11702 to three decimals
  EXPECT_NEAR(ss.B(1, 1), 0.0, 1e-15);
}

// Exact values at the operating point: A11 = -101/42, A21 = 5/6, A22 = -47/21, B11 = 7,
// B21 = -C_Bs = -52.5/47.
constexpr double kA11 = -101.0 / 42.0, kA21 = 5.0 / 6.0, kA22 = -47.0 / 21.0, kB21 = -52.5 / 47.0;

TEST(TransferFunction, PaperEquation19) {
  const TransferFunction2 g = transferFunction(paperModel(), 0);
  EXPECT_NEAR(g.b1, kB21, 1e-14);
  EXPECT_NEAR(g.b0, kA21 * 7.0 - kA11 * kB21, 1e-14);
  EXPECT_NEAR(g.a1, -(kA11 + kA22), 1e-14);
  EXPECT_NEAR(g.a0, kA11 * kA22, 1e-14);  // 4747/882
  // Against the paper's four decimals. It prints -1.170 for b1 (PAPER_NOTES item 6); its a0 =
  // 5.3822 is the product of the rounded A entries 2.4048 * 2.2381, the exact value is 5.38209.
  EXPECT_NEAR(g.b1, -1.1170, 5e-5);
  EXPECT_NEAR(g.b0, 3.1472, 5e-5);
  EXPECT_NEAR(g.a1, 4.6429, 5e-5);
  EXPECT_NEAR(g.a0, 5.3821, 5e-5);
  EXPECT_NEAR(g.a0, 5.3822, 2e-4);
  EXPECT_NEAR(g.dcGain(), g.b0 / g.a0, 1e-15);
}

TEST(TransferFunction, RefusesAnInputThatDoesNotExist) {
  EXPECT_THROW((void)transferFunction(paperModel(), 2), std::invalid_argument);
  EXPECT_THROW((void)transferFunction(paperModel(), -1), std::invalid_argument);
}

TEST(TransferFunction, EqualsStateSpaceResolventAtComplexFrequencies) {
  using C = std::complex<double>;
  const StateSpace ss = paperModel();
  for (int input = 0; input < 2; ++input) {
    const TransferFunction2 g = transferFunction(ss, input);
    for (const C s : {C(0.3, 0.7), C(0.0, 2.0), C(-1.0, 0.5), C(5.0, -3.0), C(0.0, 0.0)}) {
      const Eigen::Matrix2cd m = s * Eigen::Matrix2cd::Identity() - ss.A.cast<C>();
      const C resolvent = (ss.C.cast<C>() * m.inverse() * ss.B.col(input).cast<C>())(0, 0);
      const C ratio = (g.b1 * s + g.b0) / (s * s + g.a1 * s + g.a0);
      EXPECT_NEAR(std::abs(resolvent - ratio), 0.0, 1e-12 * (1.0 + std::abs(ratio)))
          << "input " << input << ", s = " << s;
    }
  }
}

TEST(Normalise, PaperEquation24WithTheCorrectedDenominator) {
  const SecondOrderRhpZero m = normalise(transferFunction(paperModel(), 0));
  const double a0 = kA11 * kA22, b0 = kA21 * 7.0 - kA11 * kB21, a1 = -(kA11 + kA22);
  EXPECT_NEAR(m.kp, b0 / a0, 1e-14);
  EXPECT_NEAR(m.beta, -kB21 / b0, 1e-14);
  EXPECT_NEAR(m.tau, std::sqrt(1.0 / a0), 1e-14);
  EXPECT_NEAR(m.zeta, a1 / a0 / (2.0 * std::sqrt(1.0 / a0)), 1e-14);
  // Four decimals as quoted: Kp = 0.5848 (exact 0.584748), beta = 0.3549, tau = 0.4311 (exact
  // 0.431047; sqrt(1/5.3822) = 0.431043), zeta = 1.0006. The paper's tau = 0.4275 and
  // zeta = 1.009 follow from its misprinted 0.1828 (item 8).
  EXPECT_NEAR(m.kp, 0.5848, 1e-4);
  EXPECT_NEAR(m.beta, 0.3549, 5e-5);
  EXPECT_NEAR(m.tau, std::sqrt(1.0 / 5.3822), 1e-5);
  EXPECT_NEAR(m.tau, 0.4311, 1e-4);
  EXPECT_NEAR(m.zeta, 1.0006, 5e-5);
  EXPECT_GT(std::abs(m.tau - 0.4275), 3e-3);  // the paper's value is not ours
}

TEST(Normalise, RoundTripsAPolynomialBuiltFromKnownParameters) {
  // g(s) = Kp(-beta s + 1)/(tau^2 s^2 + 2 zeta tau s + 1), expanded and made monic.
  const double kp = 1.7, beta = 0.2, tau = 0.8, zeta = 0.45;
  const TransferFunction2 g{-kp * beta / (tau * tau), kp / (tau * tau), 2.0 * zeta / tau, 1.0 / (tau * tau)};
  const SecondOrderRhpZero m = normalise(g);
  EXPECT_NEAR(m.kp, kp, 1e-12);
  EXPECT_NEAR(m.beta, beta, 1e-12);
  EXPECT_NEAR(m.tau, tau, 1e-12);
  EXPECT_NEAR(m.zeta, zeta, 1e-12);
  EXPECT_THROW((void)normalise(TransferFunction2{1.0, 0.0, 1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW((void)normalise(TransferFunction2{1.0, 1.0, 1.0, -1.0}), std::invalid_argument);
}

}  // namespace
}  // namespace cstr
