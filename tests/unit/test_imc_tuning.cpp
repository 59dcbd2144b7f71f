// IMC-PID tuning for a second-order plant with a RHP zero (paper section 3), the ultimate cycle of
// the D -> C_B loop, and what the paper's "Ziegler-Nichols" gains are (and are not).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>

#include "cstr/imc_pid_tuning.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

const VanDeVusseParams kParams{};

StateSpace paperModel() { return linearize(kParams, operatingPoint(kParams, kParams.d_s, kParams.caf_s)); }

class ImcClosedForm : public ::testing::TestWithParam<double> {};

TEST_P(ImcClosedForm, MatchesTheTableFormula) {
  const double lambda = GetParam();
  const SecondOrderRhpZero m{0.5848, 0.3549, 0.4311, 1.0006};
  const PidGains g = ImcPidTuning::fromModel(m, lambda);
  const double kc = 2.0 * m.zeta * m.tau / (m.kp * (m.beta + lambda));
  const double tau_i = 2.0 * m.zeta * m.tau;
  const double tau_d = m.tau / (2.0 * m.zeta);
  EXPECT_NEAR(g.kp, kc, 1e-12 * kc);
  EXPECT_NEAR(g.ki, kc / tau_i, 1e-12 * kc);
  EXPECT_NEAR(g.kd, kc * tau_d, 1e-12 * kc);
  // The integral and derivative times do not depend on lambda; Kc falls with it.
  EXPECT_NEAR(g.kp / g.ki, tau_i, 1e-12);
  EXPECT_NEAR(g.kd / g.kp, tau_d, 1e-12);
}

INSTANTIATE_TEST_SUITE_P(SeveralLambdas, ImcClosedForm, ::testing::Values(0.05, 0.2, 0.5, 1.0, 3.0));

TEST(ImcPidTuning, GainFallsAsTheFilterSlows) {
  const SecondOrderRhpZero m{0.5848, 0.3549, 0.4311, 1.0006};
  EXPECT_GT(ImcPidTuning::fromModel(m, 0.2).kp, ImcPidTuning::fromModel(m, 0.5).kp);
  EXPECT_GT(ImcPidTuning::fromModel(m, 0.5).kp, ImcPidTuning::fromModel(m, 2.0).kp);
}

TEST(ImcPidTuning, PaperModelValuesReproduceThePrintedGains) {
  // Section 3 with the paper's own (misprint-derived) tau = 0.4275 and zeta = 1.009, lambda = 0.5.
  const PidGains g = ImcPidTuning::fromModel({0.5848, 0.3549, 0.4275, 1.009}, 0.5);
  const PidGains printed = ImcPidTuning::paperPrinted();
  EXPECT_NEAR(printed.kp, 1.7258, 1e-12);
  EXPECT_NEAR(printed.ki, 2.00035, 1e-12);
  EXPECT_NEAR(printed.kd, 0.3654, 1e-12);
  EXPECT_NEAR(g.kp, printed.kp, 2e-3);
  EXPECT_NEAR(g.ki, printed.ki, 2e-3);
  EXPECT_NEAR(g.kd, printed.kd, 2e-3);
}

TEST(ImcPidTuning, DerivedFromModelUsesTheCorrectedLinearisation) {
  const PidGains g = ImcPidTuning::derivedFromModel(kParams, 0.5);
  const PidGains ref = ImcPidTuning::fromModel(normalise(transferFunction(paperModel(), 0)), 0.5);
  EXPECT_DOUBLE_EQ(g.kp, ref.kp);
  EXPECT_DOUBLE_EQ(g.ki, ref.ki);
  EXPECT_DOUBLE_EQ(g.kd, ref.kd);
  // Corrected tau = 0.4311, zeta = 1.0006: Kc = 2 zeta tau / (Kp (beta + lambda)).
  const double kc = 2.0 * 1.00065 * 0.43104 / (0.58474 * (0.35493 + 0.5));
  EXPECT_NEAR(g.kp, kc, 1e-3);
  EXPECT_NEAR(g.kd, 0.43104 / (2.0 * 1.00065) * kc, 1e-3);
}

TEST(ImcPidTuning, RefusesNonPositiveLambdaAndBadModels) {
  const SecondOrderRhpZero m{0.5848, 0.3549, 0.4311, 1.0006};
  EXPECT_THROW((void)ImcPidTuning::fromModel(m, 0.0), ParameterError);
  EXPECT_THROW((void)ImcPidTuning::fromModel(m, -0.5), ParameterError);
  EXPECT_THROW((void)ImcPidTuning::fromModel(m, std::nan("")), ParameterError);
  EXPECT_THROW((void)ImcPidTuning::fromModel({-0.5, 0.35, 0.43, 1.0}, 0.5), ParameterError);
  EXPECT_THROW((void)ImcPidTuning::fromModel({0.5, 0.35, 0.0, 1.0}, 0.5), ParameterError);
}

TEST(UltimateCycle, GainIsWhereTheSCoefficientVanishes) {
  const TransferFunction2 g = transferFunction(paperModel(), 0);
  const UltimateCycle u = ultimateCycle(g);
  EXPECT_NEAR(u.ku, 4.6429 / 1.1170, 1e-3);
  EXPECT_NEAR(u.ku, 4.157, 1e-3);
  EXPECT_NEAR(u.pu, 2.0 * std::numbers::pi / std::sqrt(g.a0 + u.ku * g.b0), 1e-12);
}

TEST(UltimateCycle, ClosedLoopPolesAtKuAreOnTheImaginaryAxis) {
  // Under u = K (r - y) the loop matrix is A - K B_D C; its eigenvalues are computed from the state
  // space, independently of the polynomial algebra inside ultimateCycle().
  const StateSpace ss = paperModel();
  const UltimateCycle u = ultimateCycle(transferFunction(ss, 0));
  const auto poles = [&](double k) {
    const Eigen::Matrix2d acl = ss.A - k * ss.B.col(0) * ss.C;
    return Eigen::EigenSolver<Eigen::Matrix2d>(acl).eigenvalues();
  };
  const auto at_ku = poles(u.ku);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(at_ku(i).real(), 0.0, 1e-9);
    EXPECT_NEAR(std::abs(at_ku(i).imag()), 2.0 * std::numbers::pi / u.pu, 1e-9);
  }
  // Stable just below Ku, unstable just above: Ku is the stability margin, not any gain.
  const auto below = poles(0.99 * u.ku);
  const auto above = poles(1.01 * u.ku);
  EXPECT_LT(std::max(below(0).real(), below(1).real()), -1e-3);
  EXPECT_GT(std::max(above(0).real(), above(1).real()), 1e-3);
}

TEST(UltimateCycle, RefusesAPlantWithoutRhpZero) {
  EXPECT_THROW((void)ultimateCycle(TransferFunction2{1.0, 1.0, 2.0, 1.0}), std::invalid_argument);
}

TEST(ZieglerNichols, ClassicRuleFromTheUltimateCycle) {
  const UltimateCycle u{4.0, 2.0};
  const PidGains g = zieglerNicholsPid(u);
  EXPECT_NEAR(g.kp, 2.4, 1e-12);         // 0.6 Ku
  EXPECT_NEAR(g.ki, 2.4 / 1.0, 1e-12);   // tau_I = Pu / 2
  EXPECT_NEAR(g.kd, 2.4 * 0.25, 1e-12);  // tau_D = Pu / 8
}

TEST(ZieglerNichols, PaperGainsAreNotAZieglerNicholsRule) {
  const PidGains paper = paperZieglerNicholsGains();
  EXPECT_DOUBLE_EQ(paper.kp, 0.20);
  EXPECT_DOUBLE_EQ(paper.ki, 0.95);
  EXPECT_DOUBLE_EQ(paper.kd, 0.23);
  const PidGains zn = zieglerNicholsPid(ultimateCycle(transferFunction(paperModel(), 0)));
  // Each gain differs from the rule by more than 50 % of the smaller of the two.
  const auto ratio = [](double a, double b) { return std::max(a, b) / std::min(a, b); };
  EXPECT_GT(ratio(paper.kp, zn.kp), 1.5) << "ZN kp = " << zn.kp;
  EXPECT_GT(ratio(paper.ki, zn.ki), 1.5) << "ZN ki = " << zn.ki;
  EXPECT_GT(ratio(paper.kd, zn.kd), 1.5) << "ZN kd = " << zn.kd;
  // Independent of Ku and Pu, both ZN PID rules (closed-loop and reaction-curve) set
  // tau_D / tau_I = 1/4. The paper's gains give Kd Ki / Kp^2 = 5.46, over 20 times that.
  const double paper_ratio = (paper.kd / paper.kp) / (paper.kp / paper.ki);
  EXPECT_NEAR((zn.kd / zn.kp) / (zn.kp / zn.ki), 0.25, 1e-12);
  EXPECT_GT(paper_ratio / 0.25, 20.0);
}

}  // namespace
}  // namespace cstr
