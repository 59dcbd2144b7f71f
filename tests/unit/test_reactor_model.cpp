// Steady states of the Van de Vusse reactor (paper eq. 11-12, corrected) and the set of product
// concentrations the plant can hold at all.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "cstr/reactor_model.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

const VanDeVusseParams kParams{};

TEST(SteadyState, PaperOperatingPoint) {
  // D_s = 4/7 1/min, C_Af = 10 mol/L: C_A = 3 solves k3 C_A^2 + (k1 + D) C_A - D C_Af = 0 exactly,
  // and C_B = k1 C_A / (D + k2) = 2.5 / (47/21) = 52.5/47.
  const ReactorState x = steadyState(kParams, 4.0 / 7.0, 10.0);
  EXPECT_NEAR(x.ca, 3.0, 1e-12);
  EXPECT_NEAR(x.cb, 52.5 / 47.0, 1e-12);
  EXPECT_NEAR(x.cb, 1.117021, 1e-6);
}

TEST(SteadyState, DerivativesVanishAtPaperPoint) {
  const ReactorState f = reactorDerivatives(kParams, {3.0, 52.5 / 47.0}, 4.0 / 7.0, 10.0);
  EXPECT_NEAR(f.ca, 0.0, 1e-12);
  EXPECT_NEAR(f.cb, 0.0, 1e-12);
}

TEST(SteadyState, DerivativesHaveTheModelsValueOffSteadyState) {
  // Eq. 11-12 term by term at an arbitrary point: a sign error in any term changes the numbers.
  const VanDeVusseParams p;
  const double ca = 2.0, cb = 0.5, d = 1.0, caf = 8.0;
  const ReactorState f = reactorDerivatives(p, {ca, cb}, d, caf);
  EXPECT_NEAR(f.ca, 1.0 * (8.0 - 2.0) - (5.0 / 6.0) * 2.0 - (1.0 / 6.0) * 4.0, 1e-14);
  EXPECT_NEAR(f.cb, -1.0 * 0.5 + (5.0 / 6.0) * 2.0 - (5.0 / 3.0) * 0.5, 1e-14);
}

class SteadyStateGrid : public ::testing::TestWithParam<std::pair<double, double>> {};

TEST_P(SteadyStateGrid, IsAnEquilibriumOfTheRightHandSide) {
  const auto [d, caf] = GetParam();
  const ReactorState x = steadyState(kParams, d, caf);
  EXPECT_GE(x.ca, 0.0);
  EXPECT_GE(x.cb, 0.0);
  const ReactorState f = reactorDerivatives(kParams, x, d, caf);
  // Scale: the largest single term of dC_A/dt, so the check is relative to what cancels.
  const double scale = 1.0 + d * caf;
  EXPECT_NEAR(f.ca / scale, 0.0, 1e-13) << "d = " << d << ", caf = " << caf;
  EXPECT_NEAR(f.cb / scale, 0.0, 1e-13) << "d = " << d << ", caf = " << caf;
}

INSTANTIATE_TEST_SUITE_P(SeveralInputs, SteadyStateGrid,
                         ::testing::Values(std::pair{1e-6, 10.0}, std::pair{0.1, 10.0}, std::pair{4.0 / 7.0, 10.0},
                                           std::pair{1.2921, 10.0}, std::pair{3.0, 10.0}, std::pair{50.0, 10.0},
                                           std::pair{0.5, 1.0}, std::pair{2.0, 20.0}, std::pair{4.0 / 7.0, 11.0}));

TEST(SteadyState, RefusesNegativeInputs) {
  EXPECT_THROW((void)steadyState(kParams, -0.1, 10.0), ParameterError);
  EXPECT_THROW((void)steadyState(kParams, 0.5, -1.0), ParameterError);
}

TEST(SteadyState, CurveSamplesTheGridEndpoints) {
  const auto curve = steadyStateCurve(kParams, 10.0, 0.0, 2.0, 5);
  ASSERT_EQ(curve.size(), 5U);
  EXPECT_DOUBLE_EQ(curve.front().d, 0.0);
  EXPECT_DOUBLE_EQ(curve.back().d, 2.0);
  EXPECT_DOUBLE_EQ(curve[2].d, 1.0);
  EXPECT_NEAR(curve.front().cb, 0.0, 1e-15);  // no feed, no product
  EXPECT_NEAR(curve[2].cb, steadyState(kParams, 1.0, 10.0).cb, 1e-15);
  EXPECT_THROW((void)steadyStateCurve(kParams, 10.0, 0.0, 2.0, 1), std::invalid_argument);
}

TEST(MaximumProduct, IsAtTheKnownPeak) {
  const SteadyStatePoint top = maximumProduct(kParams, 10.0);
  EXPECT_NEAR(top.d, 1.2921, 1e-4);
  EXPECT_NEAR(top.cb, 1.2660, 1e-4);
}

TEST(MaximumProduct, SteadyStateSlopeChangesSignThere) {
  // dC_B/dD at steady state by central differences: rising to the left of the peak, falling right.
  const SteadyStatePoint top = maximumProduct(kParams, 10.0);
  const auto slope = [](double d) {
    const double h = 1e-6;
    return (steadyState(kParams, d + h, 10.0).cb - steadyState(kParams, d - h, 10.0).cb) / (2.0 * h);
  };
  for (const double off : {0.5, 0.05, 0.005}) {
    EXPECT_GT(slope(top.d - off), 0.0) << "left of the peak by " << off;
    EXPECT_LT(slope(top.d + off), 0.0) << "right of the peak by " << off;
    EXPECT_LT(steadyState(kParams, top.d - off, 10.0).cb, top.cb);
    EXPECT_LT(steadyState(kParams, top.d + off, 10.0).cb, top.cb);
  }
  EXPECT_NEAR(slope(top.d), 0.0, 1e-4);
}

TEST(MaximumProduct, ScalesWithFeed) {
  // More feed, more product at the peak.
  EXPECT_GT(maximumProduct(kParams, 11.0).cb, maximumProduct(kParams, 10.0).cb + 0.05);
}

TEST(InputsForSetpoint, TwoRootsThatMapBack) {
  const auto roots = inputsForSetpoint(kParams, 10.0, 1.0);
  ASSERT_EQ(roots.size(), 2U);
  const double d_peak = maximumProduct(kParams, 10.0).d;
  EXPECT_LT(roots[0], d_peak);
  EXPECT_GT(roots[1], d_peak);
  for (const double d : roots) EXPECT_NEAR(steadyState(kParams, d, 10.0).cb, 1.0, 1e-9) << "D = " << d;
}

TEST(InputsForSetpoint, NominalSetpointIncludesNominalInput) {
  const auto roots = inputsForSetpoint(kParams, 10.0, 52.5 / 47.0);
  ASSERT_EQ(roots.size(), 2U);
  EXPECT_NEAR(roots[0], 4.0 / 7.0, 1e-8);
}

TEST(InputsForSetpoint, NoRootAboveThePeakOrBelowZero) {
  EXPECT_TRUE(inputsForSetpoint(kParams, 10.0, 1.3).empty());
  EXPECT_TRUE(inputsForSetpoint(kParams, 10.0, -0.1).empty());
}

TEST(ReachableSet, FullInputRangeContainsThePeak) {
  const ReachableSet r = reachableSet(kParams, 10.0, 0.0, 5.0);
  EXPECT_NEAR(r.cb_lo, 0.0, 1e-12);
  EXPECT_NEAR(r.cb_hi, 1.2660, 1e-4);
  EXPECT_NEAR(r.d_at_max, 1.2921, 1e-4);
  EXPECT_TRUE(r.contains(52.5 / 47.0));
  EXPECT_TRUE(r.contains(1.2));
  EXPECT_TRUE(r.contains(1.0));
  EXPECT_FALSE(r.contains(1.3));
  EXPECT_FALSE(r.contains(1.2661));
  EXPECT_FALSE(r.contains(-0.01));
}

TEST(ReachableSet, InputRangeBelowThePeakEndsAtItsUpperInput) {
  const ReachableSet r = reachableSet(kParams, 10.0, 0.2, 1.0);
  EXPECT_NEAR(r.cb_lo, steadyState(kParams, 0.2, 10.0).cb, 1e-12);
  EXPECT_NEAR(r.cb_hi, steadyState(kParams, 1.0, 10.0).cb, 1e-12);
  EXPECT_DOUBLE_EQ(r.d_at_max, 1.0);
  EXPECT_NEAR(r.cb_hi, 1.25, 1e-12);  // C_B(D = 1) = 1.25 exactly
  EXPECT_TRUE(r.contains(1.25));
  EXPECT_FALSE(r.contains(1.255));  // reachable with more flow, not within [0.2, 1.0]
}

TEST(ReachableSet, RefusesBadRanges) {
  EXPECT_THROW((void)reachableSet(kParams, 10.0, -0.1, 5.0), ParameterError);
  EXPECT_THROW((void)reachableSet(kParams, 10.0, 2.0, 1.0), std::invalid_argument);
  EXPECT_THROW((void)reachableSet(kParams, 10.0, 1.0, 1.0), std::invalid_argument);
}

TEST(VanDeVusseParams, ValidateNamesTheField) {
  VanDeVusseParams p;
  EXPECT_NO_THROW(p.validate());
  p.k2 = -1.0;
  try {
    p.validate();
    FAIL() << "negative k2 accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("k2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cstr
