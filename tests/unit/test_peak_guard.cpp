// PeakGuard and FeedObserver: the yield peak, the branch, the setpoint in force, and the guarded
// loop that an unreachable setpoint once drove past the peak for good (issue "The loop protects
// itself"), on the nonlinear reactor integrated by CVODE.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "cstr/control_session.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/feed_observer.hpp"
#include "cstr/peak_guard.hpp"
#include "cstr/plant.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

constexpr double kDt = 0.01;  // [min], the services' period

TEST(PeakGuard, PeakLimitAndClampAtTheNominalFeed) {
  const PeakGuard g{PeakGuardRules{}};
  const PeakAssessment a = g.assess(10.0, 1.3, 0.9, kDt);
  EXPECT_NEAR(a.d_peak, 1.2921, 2e-4);
  EXPECT_NEAR(a.cb_peak, 1.26599, 1e-5);
  EXPECT_NEAR(a.u_limit, 0.97 * a.d_peak, 1e-12);
  // The margin costs little: C_B(D) is flat at its top.
  EXPECT_LT(a.cb_peak - a.cb_limit, 3e-4);
  EXPECT_GT(a.cb_peak - a.cb_limit, 0.0);
  EXPECT_TRUE(a.clamped());
  EXPECT_DOUBLE_EQ(a.setpoint, a.cb_limit);
  EXPECT_EQ(a.branch, Branch::Low);
  EXPECT_FALSE(a.recovering());

  const PeakAssessment b = g.assess(10.0, 1.2, 0.9, kDt);
  EXPECT_FALSE(b.clamped());
  EXPECT_DOUBLE_EQ(b.setpoint, 1.2);
}

TEST(PeakGuard, TheFeedMovesTheReachableMaximumNotThePeakInput) {
  const PeakGuard g{PeakGuardRules{}};
  EXPECT_TRUE(g.reachable(11.0).contains(1.3));
  EXPECT_FALSE(g.reachable(10.0).contains(1.3));
  EXPECT_NEAR(g.reachable(11.0).cb_hi, 1.3645, 5e-4);
  // D* hardly moves with C_Af: a wrong estimate of the feed still keeps D left of the peak.
  EXPECT_NEAR(g.assess(9.0, 1.0, 0.5, kDt).d_peak, 1.285, 1e-3);
  EXPECT_NEAR(g.assess(11.0, 1.0, 0.5, kDt).d_peak, 1.2987, 1e-3);
  // A feed that is not a number is assessed at the nominal one.
  EXPECT_NEAR(g.assess(std::nan(""), 1.0, 0.5, kDt).d_peak, 1.2921, 2e-4);
}

TEST(PeakGuard, PastThePeakTheCapDescendsFromTheAppliedInput) {
  const PeakGuard g{PeakGuardRules{}};
  const PeakAssessment a = g.assess(10.0, 1.2, 5.0, kDt);
  EXPECT_EQ(a.branch, Branch::High);
  EXPECT_TRUE(a.recovering());
  EXPECT_NEAR(a.u_cap, 5.0 - 5.0 * kDt, 1e-12);
  // Close above the limit the cap meets the limit, never goes below it.
  EXPECT_DOUBLE_EQ(g.assess(10.0, 1.2, a.u_limit + 0.01, kDt).u_cap, a.u_limit);
}

TEST(PeakGuard, AnActuatorLimitBelowThePeakIsTheLimit) {
  PeakGuardRules r;
  r.limits = {0.0, 1.0};
  const PeakGuard g{r};
  const PeakAssessment a = g.assess(10.0, 1.26, 0.9, kDt);
  EXPECT_DOUBLE_EQ(a.u_limit, 1.0);
  EXPECT_NEAR(a.cb_limit, steadyState(r.model, 1.0, 10.0).cb, 1e-12);
  EXPECT_TRUE(a.clamped());
}

TEST(PeakGuard, RulesAreValidated) {
  PeakGuardRules r;
  r.margin = 0.7;
  EXPECT_THROW(PeakGuard{r}, ParameterError);
  r = {};
  r.recovery_rate = 0.0;
  EXPECT_THROW(PeakGuard{r}, ParameterError);
}

// The reactor driven at D with the feed changing under it; the observer sees only C_A and D.
TEST(FeedObserver, FindsAFeedStepFromCaAlone) {
  const VanDeVusseParams p;
  const double d = p.d_s;
  NonlinearReactorPlant plant(p, steadyState(p, d, 10.0));
  FeedObserver obs(p);
  double caf = 10.0;
  obs.update(plant.state().ca, d, kDt);
  EXPECT_NEAR(obs.estimate(), 10.0, 1e-6);  // started at the C_A balance's steady state
  for (int k = 1; k <= 450; ++k) {
    if (k == 100) caf = 11.0;
    plant.step(d, caf, kDt);
    obs.update(plant.state().ca, d, kDt);
    if (k == 100 + 150) {
      EXPECT_NEAR(obs.estimate(), 11.0, 0.05) << "1.5 min after the step";
    }
  }
  EXPECT_NEAR(obs.estimate(), 11.0, 0.005);
}

TEST(FeedObserver, NoFeedSaysNothingAboutItsConcentration) {
  FeedObserver obs{VanDeVusseParams{}};
  obs.update(3.0, 0.0, kDt);
  EXPECT_DOUBLE_EQ(obs.estimate(), VanDeVusseParams{}.caf_s);
  obs.update(2.0, 0.0, kDt);
  EXPECT_DOUBLE_EQ(obs.estimate(), VanDeVusseParams{}.caf_s);
}

// One guarded (or unguarded) loop over the nonlinear plant, the session in charge of it.
struct GuardedLoop {
  VanDeVusseParams p;
  NonlinearReactorPlant plant;
  std::unique_ptr<ControlSession> session;
  double u;
  double caf;
  double setpoint;
  double max_u = 0.0;
  double max_step = 0.0;
  uint64_t seq = 0;

  GuardedLoop(const std::string& algorithm, bool guarded, double d0, double caf0, double r0)
      : plant(p, steadyState(p, d0, caf0)), u(d0), caf(caf0), setpoint(r0) {
    ControllerConfig c;
    c.algorithm = parseAlgorithm(algorithm);
    if (c.algorithm == Algorithm::Hybrid || c.algorithm == Algorithm::Smc) {
      c.set("switching", "sat");
      c.set("phi", "0.5");
    }
    session = std::make_unique<ControlSession>(SessionConfig{algorithm, kDt, 3.0}, makeController(c),
                                               guarded ? std::optional<PeakGuardRules>(reactorGuard(c)) : std::nullopt);
    session->onEpoch(1, algorithm, "test");
  }
  void run(double minutes, bool measure_feed = true) {
    for (int k = 0; k < static_cast<int>(std::lround(minutes / kDt)); ++k) {
      const auto x = plant.state();
      ++seq;
      Sample m{seq,     static_cast<double>(seq) * kDt,  setpoint, x.cb, x.ca, u,
               seq - 1, session->config().controller_id, true};
      if (measure_feed) m.c_af = caf;
      const Answer a = session->onSample(m);
      ASSERT_EQ(a.kind, Answer::Kind::Answered);
      max_step = std::max(max_step, std::abs(a.u - u));
      u = a.u;
      max_u = std::max(max_u, u);
      plant.step(u, caf, kDt);
    }
  }
  double cb() const { return plant.state().cb; }
};

class GuardedLoops : public ::testing::TestWithParam<const char*> {};

// The sequence: C_Af 11, setpoint 1.3 (reachable), C_Af 10 (1.3 no longer is), then 1.2.
TEST_P(GuardedLoops, AnUnreachableSetpointHoldsTheMaximumAndAReachableOneIsReached) {
  const PeakGuard guard{PeakGuardRules{}};
  // Model minutes per phase: the slowest shipped laws (the paper's ZN PID, smc's integral
  // surface) take ~20 min near the peak, where the gain dC_B/dD tends to 0.
  constexpr double kPhase = 30.0;
  GuardedLoop l(GetParam(), true, VanDeVusseParams{}.d_s, 11.0, 1.3);
  l.run(kPhase);
  EXPECT_NEAR(l.cb(), 1.3, 2e-3);
  l.caf = 10.0;
  l.max_u = 0.0;
  l.run(kPhase);
  const PeakAssessment a = guard.assess(10.0, 1.3, l.u, kDt);
  EXPECT_LE(l.max_u, a.u_limit + 1e-9) << "D crossed the guard's limit";
  EXPECT_NEAR(l.cb(), a.cb_limit, 5e-3) << "not at the reachable maximum";
  l.setpoint = 1.2;
  l.run(kPhase);
  EXPECT_NEAR(l.cb(), 1.2, 2e-3);
  EXPECT_LT(l.u, a.d_peak);
}

// Found far past the peak (a restart there): back to the low branch without a jump in D.
TEST_P(GuardedLoops, FoundPastThePeakItSteersBackBumplessly) {
  GuardedLoop l(GetParam(), true, 5.0, 10.0, 1.2);
  ASSERT_LT(l.cb(), 0.9);
  l.run(30.0, false);  // with the observer's estimate of the feed
  EXPECT_NEAR(l.cb(), 1.2, 3e-3);
  EXPECT_LT(l.u, 1.2921);
  EXPECT_LE(l.max_step, 5.0 * kDt + 0.05) << "the recovery jumped";
}

// smc stand-alone (the paper gives it no U_C; ours integrates S with c = 0.1 1/min) settles in
// tens of minutes near the peak, so it is checked for the guard alone, below.
INSTANTIATE_TEST_SUITE_P(EveryShippedLaw, GuardedLoops, ::testing::Values("pid", "imc-pid", "hybrid", "cascade-smc"));

TEST(GuardedLoops, TheSlowSmcNeverCrossesThePeakEither) {
  const PeakGuard guard{PeakGuardRules{}};
  GuardedLoop l("smc", true, VanDeVusseParams{}.d_s, 10.0, 1.3);
  l.run(60.0);
  EXPECT_LE(l.max_u, guard.assess(10.0, 1.3, l.u, kDt).u_limit + 1e-9);
  EXPECT_GT(l.cb(), 1.2);
}

// The same sequence without the guard: the defect the guard removes (so the test above can fail).
TEST(GuardedLoops, WithoutTheGuardTheHybridIsLostPastThePeak) {
  GuardedLoop l("hybrid", false, VanDeVusseParams{}.d_s, 11.0, 1.3);
  l.run(30.0);
  l.caf = 10.0;
  l.run(30.0);
  l.setpoint = 1.2;
  l.run(30.0);
  EXPECT_LT(l.cb(), 1.0);
  EXPECT_GT(l.u, 4.9);
}

}  // namespace
}  // namespace cstr
