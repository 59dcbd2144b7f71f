// ControlSession and OwnershipPolicy: the per-sample decisions of cstr-controller and of the
// historian's re-execution, which fault tests with real processes covered before.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "cstr/control_session.hpp"
#include "cstr/plant_sequence.hpp"
#include "cstr/pid_controller.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

// A law that writes down every call the session makes, and can be told to fail.
struct Journal {
  std::vector<std::string> calls;
  double last_dt = 0.0;
  double last_activate_u = std::nan("");
  double last_activate_r = std::nan("");
  double last_align_u = std::nan("");
};

class RecordingLaw final : public Controller {
 public:
  enum class Failure { None, ThrowOnUpdate, ThrowOnActivate, NonFiniteOutput };
  RecordingLaw(Journal& j, Failure f = Failure::None) : j_(j), failure_(f) {}
  std::string_view algorithm() const noexcept override { return "recording"; }
  void activate(double u, double r, const ProcessMeasurement&) override {
    j_.calls.push_back("activate");
    j_.last_activate_u = u;
    j_.last_activate_r = r;
    if (failure_ == Failure::ThrowOnActivate) throw std::runtime_error("C_A is not finite");
    u_ = u;
  }
  double update(double r, const ProcessMeasurement& y, double dt) override {
    j_.calls.push_back("update");
    j_.last_dt = dt;
    if (failure_ == Failure::ThrowOnUpdate) throw std::runtime_error("the law diverged");
    if (failure_ == Failure::NonFiniteOutput) return std::numeric_limits<double>::quiet_NaN();
    u_ += 0.1 * (r - y.c_b);
    return u_;
  }
  void track(double, double, const ProcessMeasurement&, double) override { j_.calls.push_back("track"); }
  void align(double u) override {
    j_.calls.push_back("align");
    j_.last_align_u = u;
    u_ = u;
  }
  void reset() override {}
  void setParameter(std::string_view key, double) override {
    if (key == "bad") throw ParameterError("bad = 1 is out of range; allowed: none");
    j_.calls.push_back("set " + std::string(key));
  }
  std::vector<std::pair<std::string, double>> parameters() const override { return {}; }
  const InputLimits& limits() const noexcept override { return limits_; }
  void fail(Failure f) { failure_ = f; }

 private:
  Journal& j_;
  Failure failure_;
  double u_ = 0.0;
  InputLimits limits_ = InputLimits::unbounded();
};

constexpr double kPeriod = 0.01;

// The plant's stream: one sample per period, applied by whoever `by` says.
struct Stream {
  uint64_t seq = 0;
  double t = 0.0;
  std::string by;  // who the plant applied ("" = nobody yet, STARTING)
  uint64_t applied_seq = 0;
  bool normal = false;
  Sample next(double u_applied = 0.8, double setpoint = 1.1, double c_b = 1.0) {
    Sample s{seq, t, setpoint, c_b, 2.5, u_applied, applied_seq, by, normal};
    ++seq;
    t += kPeriod;
    return s;
  }
  void appliedBy(std::string who, uint64_t answered) {
    by = std::move(who);
    applied_seq = answered;
    normal = true;
  }
};

struct Fixture {
  Journal journal;
  RecordingLaw* law = nullptr;
  std::unique_ptr<ControlSession> session;
  explicit Fixture(RecordingLaw::Failure f = RecordingLaw::Failure::None, std::string id = "pid") {
    auto l = std::make_unique<RecordingLaw>(journal, f);
    law = l.get();
    session = std::make_unique<ControlSession>(SessionConfig{std::move(id), kPeriod, 3.0}, std::move(l));
  }
  std::vector<std::string> take() { return std::exchange(journal.calls, {}); }
};

using Calls = std::vector<std::string>;

TEST(ControlSession, ActivatesOnTheFirstSampleFromTheInputInForceWithTheNominalPeriod) {
  Fixture f;
  Stream s;
  const Answer a = f.session->onSample(s.next(0.8));
  EXPECT_EQ(a.kind, Answer::Kind::Answered);
  EXPECT_EQ(a.activation, Activation::First);
  EXPECT_EQ(f.take(), (Calls{"activate", "update"}));
  EXPECT_DOUBLE_EQ(f.journal.last_activate_u, 0.8);
  EXPECT_DOUBLE_EQ(f.journal.last_dt, kPeriod);
  EXPECT_NEAR(a.u, 0.8 + 0.1 * (1.1 - 1.0), 1e-15);
  EXPECT_TRUE(a.command);  // a standby answers too: the plant's ownership reader picks
  EXPECT_EQ(f.session->role(), ControlRole::Standby);
  EXPECT_EQ(f.session->lastSeq(), 0u);
  // Later samples: no activation, dt from the model times.
  s.t += 0.005;
  const Answer b = f.session->onSample(s.next());
  EXPECT_EQ(b.activation, Activation::None);
  EXPECT_NEAR(f.journal.last_dt, 0.015, 1e-15);
}

// A study's loop (runClosedLoop) starts at the steady state before its setpoint step: the law is
// activated on that state, and the step's first sample is an update, not a second activation.
TEST(ControlSession, ActivateOnStartsTheLawWithoutAnsweringAndTheNextSampleUpdatesIt) {
  Fixture f;
  Stream s;
  s.appliedBy("pid", 0);
  const Answer a = f.session->activateOn(s.next(0.8, 1.0, 1.0));
  EXPECT_EQ(a.kind, Answer::Kind::Answered);
  EXPECT_EQ(a.activation, Activation::First);
  EXPECT_FALSE(a.command) << "nothing to send: the input in force stays";
  EXPECT_DOUBLE_EQ(a.u, 0.8);
  EXPECT_EQ(f.take(), (Calls{"activate"}));
  EXPECT_DOUBLE_EQ(f.journal.last_activate_r, 1.0) << "the setpoint before the step";
  const Answer b = f.session->onSample(s.next(0.8, 1.1, 1.0));
  EXPECT_EQ(b.activation, Activation::None);
  EXPECT_EQ(f.take(), (Calls{"update"})) << "its own input applied: no align";
  EXPECT_NEAR(f.journal.last_dt, kPeriod, 1e-15) << "dt from the activation's model time";
  EXPECT_NEAR(b.u, 0.8 + 0.1 * (1.1 - 1.0), 1e-15) << "the step answered by the law";
  EXPECT_EQ(f.session->lastSeq(), 1u);

  Fixture g(RecordingLaw::Failure::ThrowOnActivate);
  const Answer c = g.session->activateOn(Stream{}.next());
  EXPECT_EQ(c.kind, Answer::Kind::Faulted);
  EXPECT_EQ(g.session->role(), ControlRole::Fault);
  EXPECT_FALSE(g.session->activated());
}

TEST(ControlSession, FirstAnswerOfARealPidContinuesFromTheAppliedInput) {
  PidParameters p;
  p.gains = {2.0, 5.0, 0.0};
  p.limits = {0.0, 5.0};
  ControlSession session(SessionConfig{"pid", kPeriod, 3.0}, std::make_unique<PidController>(p));
  Stream s;
  const Answer a = session.onSample(s.next(0.7, 1.1, 1.0));
  // Bumpless: only the law's own step (integral over one period) separates it from 0.7;
  // without activation the proportional term alone would put it at 0.2.
  EXPECT_NEAR(a.u, 0.7 + 5.0 * 0.1 * kPeriod, 1e-9);
}

// The re-execution of a record joined while pid was in charge: the law is known, its integral is
// not. A session started 50 samples late, from the input then applied, keeps a constant offset to
// the controller; continued from the controller's own answer after its warm-up, it gives the
// controller's answers from then on.
TEST(ControlSession, AWarmStartContinuedFromTheControllersOwnAnswerFollowsItExactly) {
  PidParameters p;
  p.gains = {0.2, 0.95, 0.23};
  p.limits = {0.0, 5.0};
  p.derivative_on = DerivativeOn::Measurement;
  const auto pid = [&] {
    return ControlSession(SessionConfig{"pid", kPeriod, 3.0}, std::make_unique<PidController>(p));
  };
  ControlSession controller = pid(), late = pid(), continued = pid();
  Stream s;
  s.appliedBy("pid", 0);
  double u = 0.7, offset = 0.0;
  for (int k = 0; k < 120; ++k) {
    const double c_b = 1.0 + 0.05 * std::sin(0.1 * k);  // a transient the integral remembers
    const Sample m = s.next(u, 1.1, c_b);
    const double answer = controller.onSample(m).u;
    if (k >= 50) {
      const double a = late.onSample(m).u, b = continued.onSample(m).u;
      if (k == 54) continued.continueFrom(answer);  // the warm-up's last sample
      if (k > 54) {
        EXPECT_NEAR(b, answer, 1e-12) << "sample " << k;
        offset = std::max(offset, std::abs(a - answer));
      }
    }
    u = answer;
  }
  EXPECT_GT(offset, 1e-6) << "without continueFrom the unknown integral stays an offset";
}

TEST(ControlSession, AlignsOnlyWhenSomeoneElseSuppliedTheInputOrThePlantHoldsIt) {
  Fixture f;
  Stream s;
  f.session->onSample(s.next());
  f.take();
  s.appliedBy("smc", 0);  // another controller's input
  f.session->onSample(s.next(0.9));
  EXPECT_EQ(f.take(), (Calls{"align", "update"}));
  EXPECT_DOUBLE_EQ(f.journal.last_align_u, 0.9);
  s.appliedBy("pid", 1);  // our own answer, applied late: re-basing on it would feed the delay back
  f.session->onSample(s.next(0.85));
  EXPECT_EQ(f.take(), (Calls{"update"}));
  s.normal = false;  // ours, but the plant holds it in fail-safe
  f.session->onSample(s.next(0.5));
  EXPECT_EQ(f.take(), (Calls{"align", "update"}));
  EXPECT_DOUBLE_EQ(f.journal.last_align_u, 0.5);
}

TEST(ControlSession, SkipsDuplicatesReorderedAndNonFiniteSamplesThenSpansTheirPeriod) {
  Fixture f;
  Stream s;
  f.session->onSample(s.next());
  f.session->onSample(s.next());
  f.take();
  Stream again = s;
  again.seq = 1;  // a duplicate of the last sample
  EXPECT_EQ(f.session->onSample(again.next()).kind, Answer::Kind::Skipped);
  again.seq = 0;  // reordered
  EXPECT_EQ(f.session->onSample(again.next()).kind, Answer::Kind::Skipped);
  const Answer nan = f.session->onSample(s.next(0.8, std::nan("")));
  EXPECT_EQ(nan.kind, Answer::Kind::Skipped);
  EXPECT_FALSE(nan.command);
  EXPECT_TRUE(f.take().empty());
  const Answer a = f.session->onSample(s.next());
  EXPECT_EQ(a.kind, Answer::Kind::Answered);
  EXPECT_EQ(a.activation, Activation::None);  // a skipped sample is no reason to start over
  EXPECT_NEAR(f.journal.last_dt, 2 * kPeriod, 1e-12);
  EXPECT_EQ(f.session->lastSeq(), 3u);
}

TEST(ControlSession, ReactivatesAfterASilenceLongerThanOneAndAHalfDeadlines) {
  Fixture f;
  Stream s;
  f.session->onSample(s.next());
  f.take();
  EXPECT_NEAR(f.session->silenceLimit(), 0.045, 1e-15);
  s.t += 0.04 - kPeriod;  // 0.04 min since the last sample: within the limit, one long dt
  Answer a = f.session->onSample(s.next());
  EXPECT_EQ(a.activation, Activation::None);
  EXPECT_NEAR(f.journal.last_dt, 0.04, 1e-12);
  f.take();
  s.t += 0.05 - kPeriod;  // 0.05 min: the plant held its input meanwhile; start over from it
  a = f.session->onSample(s.next(0.6));
  EXPECT_EQ(a.reactivating, Activation::Silence);
  EXPECT_EQ(a.activation, Activation::Silence);
  EXPECT_NEAR(a.silence, 0.05, 1e-12);
  EXPECT_EQ(f.take(), (Calls{"activate", "update"}));
  EXPECT_DOUBLE_EQ(f.journal.last_activate_u, 0.6);
  EXPECT_DOUBLE_EQ(f.journal.last_dt, kPeriod);  // not the gap: no error integrated over it
}

TEST(ControlSession, SilenceFollowedByANonFiniteSampleActivatesOnTheNextFiniteOne) {
  Fixture f;
  Stream s;
  f.session->onSample(s.next());
  s.t += 0.1;
  const Answer skipped = f.session->onSample(s.next(std::nan("")));
  EXPECT_EQ(skipped.reactivating, Activation::Silence);
  EXPECT_EQ(skipped.kind, Answer::Kind::Skipped);
  f.take();
  const Answer a = f.session->onSample(s.next());
  EXPECT_EQ(a.activation, Activation::Silence);
  EXPECT_EQ(f.take(), (Calls{"activate", "update"}));
}

TEST(ControlSession, ReactivatesWhenThePlantSequenceGoesBackByMoreThan100) {
  Fixture f;
  Stream s;
  s.seq = 500;
  f.session->onSample(s.next());
  f.take();
  Stream restarted;  // the plant restarted from sample 0
  restarted.t = 0.0;
  const Answer a = f.session->onSample(restarted.next(0.4));
  EXPECT_EQ(a.reactivating, Activation::PlantRestart);
  EXPECT_EQ(a.activation, Activation::PlantRestart);
  EXPECT_EQ(a.previous_seq, 500u);
  EXPECT_EQ(f.take(), (Calls{"activate", "update"}));
  EXPECT_EQ(f.session->lastSeq(), 0u);
  // Back by 100 or less is a late duplicate, not a restart.
  Stream late;
  late.seq = 0;
  s.seq = 100;
  f.session->onSample(s.next());
  late.seq = 1;
  EXPECT_EQ(f.session->onSample(late.next()).kind, Answer::Kind::Skipped);
}

TEST(ControlSession, ReactivateOnRequestStartsOverOnTheNextSample) {
  Fixture f;
  Stream s;
  f.session->reactivate();  // not yet activated: stays a first activation
  EXPECT_EQ(f.session->onSample(s.next()).activation, Activation::First);
  f.session->reactivate();
  EXPECT_FALSE(f.session->activated());
  f.take();
  EXPECT_EQ(f.session->onSample(s.next()).activation, Activation::Requested);
  EXPECT_EQ(f.take(), (Calls{"activate", "update"}));
}

TEST(ControlSession, RetuneAppliesOtherKeysInOrderThenTheGainsAndReportsRefusedKeys) {
  Fixture f;
  const auto refused = f.session->retune({{"kd", 0.1}, {"phi", 0.2}, {"kp", 2.0}, {"bad", 1.0}, {"c", 3.0}, {"ki", 4}});
  EXPECT_EQ(f.take(), (Calls{"set phi", "set c", "set kp", "set ki", "set kd"}));
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_EQ(refused[0].first, "bad");
  EXPECT_NE(refused[0].second.find("out of range"), std::string::npos);
}

TEST(ControlSession, RetuneOfARealPidKeepsTheOutputContinuous) {
  PidParameters p;
  p.gains = {2.0, 5.0, 0.0};
  ControlSession session(SessionConfig{"pid", kPeriod, 3.0}, std::make_unique<PidController>(p));
  Stream s;
  s.appliedBy("pid", 0);
  double u = 0;
  for (int k = 0; k < 50; ++k) u = session.onSample(s.next(u, 1.1, 1.0)).u;
  EXPECT_TRUE(session.retune({{"kp", 4.0}}).empty());
  const double after = session.onSample(s.next(u, 1.1, 1.0)).u;
  EXPECT_NEAR(after, u + 5.0 * 0.1 * kPeriod, 1e-9);  // the integrator absorbed the new kp
}

TEST(OwnershipPolicy, TheSupervisorsEpochNamesTheRoleAndAStaleEpochIsIgnored) {
  Fixture f;
  auto c = f.session->onEpoch(2, "pid", "start");
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->before, ControlRole::Standby);
  EXPECT_EQ(c->after, ControlRole::Active);
  EXPECT_EQ(c->why, "epoch 2 (start) names pid");
  EXPECT_EQ(f.session->ownership().epoch(), 2u);
  c = f.session->onEpoch(2, "pid", "repeat");  // same role: set again, so the status is published
  ASSERT_TRUE(c.has_value());
  EXPECT_FALSE(c->changed());
  EXPECT_FALSE(f.session->onEpoch(1, "smc", "stale").has_value());
  EXPECT_EQ(f.session->role(), ControlRole::Active);
  c = f.session->onEpoch(3, "smc", "swap");
  EXPECT_EQ(c->after, ControlRole::Standby);
  EXPECT_EQ(f.session->ownership().named(), "smc");
}

TEST(OwnershipPolicy, AloneAtStartUpTheFirstAppliedAnswerMakesUsActive) {
  Fixture f;
  Stream s;
  const Answer first = f.session->onSample(s.next());
  EXPECT_TRUE(first.roles.empty());  // STARTING: nobody applied yet
  s.appliedBy("pid", 0);
  const Answer a = f.session->onSample(s.next());
  ASSERT_EQ(a.roles.size(), 1u);
  EXPECT_EQ(a.roles[0].after, ControlRole::Active);
  EXPECT_EQ(a.roles[0].why, "the plant applies our commands (failover by ownership)");
  // Decided before this sample's answer: the status published with it reports the one before
  // (its commands_sent counts up to there).
  EXPECT_EQ(a.roles[0].last_seq, 0u);
  EXPECT_DOUBLE_EQ(a.roles[0].last_u, first.u);
  EXPECT_EQ(f.session->lastSeq(), 1u);
  // Not named by any epoch and no one else ever had the loop: no claim, the priority decides.
  EXPECT_FALSE(f.session->ownership().claim().has_value());
}

TEST(OwnershipPolicy, FailoverFromAnotherOwnerNeedsTwoHandOversOfAppliedAnswers) {
  Fixture f;
  Stream s;
  f.session->onEpoch(4, "smc", "start");
  s.appliedBy("smc", 0);
  for (int k = 0; k < 5; ++k) f.session->onSample(s.next());
  ASSERT_EQ(f.session->ownership().handOver(), 4u);  // ceil(3 deadlines) + 1
  // The owner's lease lapses on a starved host: the plant applies us for 7 samples, then smc is back.
  for (uint64_t k = 0; k < 7; ++k) {
    s.appliedBy("pid", s.seq - 1);
    EXPECT_TRUE(f.session->onSample(s.next()).roles.empty()) << k;
  }
  s.appliedBy("smc", s.seq - 1);
  f.session->onSample(s.next());
  EXPECT_EQ(f.session->ownership().appliedStreak(), 0u);
  // Now smc is gone for good: the eighth consecutive applied answer takes the loop.
  for (uint64_t k = 1; k <= 8; ++k) {
    s.appliedBy("pid", s.seq - 1);
    const Answer a = f.session->onSample(s.next());
    EXPECT_EQ(a.roles.empty(), k < 8) << k;
  }
  EXPECT_EQ(f.session->role(), ControlRole::Active);
  // In charge by failover the supervisor has not confirmed: between epoch 4's owner and epoch 5's.
  EXPECT_EQ(f.session->ownership().claim(), std::optional<int32_t>(1000 + 2 * 4 + 1));
  // The supervisor confirms with epoch 5 naming us.
  f.session->onEpoch(5, "pid", "failover");
  EXPECT_EQ(f.session->ownership().claim(), std::optional<int32_t>(1000 + 2 * 5));
}

TEST(OwnershipPolicy, AfterADemotionOurAnswersAppliedWithinTheHandOverAreNotAFailover) {
  Fixture f;
  Stream s;
  f.session->onEpoch(1, "pid", "start");
  s.appliedBy("pid", 0);
  for (int k = 0; k < 10; ++k) {
    s.applied_seq = s.seq == 0 ? 0 : s.seq - 1;
    f.session->onSample(s.next());
  }
  const uint64_t demoted_at = f.session->lastSeq();  // 9
  f.session->onEpoch(2, "smc", "swap");
  EXPECT_EQ(f.session->role(), ControlRole::Standby);
  // The plant still applies our answers up to demoted_at + hand-over (smc's first command is on its way).
  for (uint64_t answered = demoted_at; answered <= demoted_at + 4; ++answered) {
    s.appliedBy("pid", answered);
    EXPECT_TRUE(f.session->onSample(s.next()).roles.empty()) << answered;
  }
  // Past the hand-over, still ours (smc never came): a failover, at once (the loop was only ever ours).
  s.appliedBy("pid", demoted_at + 5);
  const Answer a = f.session->onSample(s.next());
  ASSERT_EQ(a.roles.size(), 1u);
  EXPECT_EQ(a.roles[0].after, ControlRole::Active);
}

TEST(OwnershipPolicy, ActiveByFailoverYieldsWhenThePlantAppliesAnotherController) {
  Fixture f;
  Stream s;
  s.appliedBy("pid", 0);
  f.session->onSample(s.next());
  ASSERT_EQ(f.session->role(), ControlRole::Active);
  s.appliedBy("smc", 0);
  const Answer a = f.session->onSample(s.next());
  ASSERT_EQ(a.roles.size(), 1u);
  EXPECT_EQ(a.roles[0].after, ControlRole::Standby);
  EXPECT_EQ(a.roles[0].why, "the plant applies smc");
  // Named by the supervisor, it does not yield to what the plant applies.
  f.session->onEpoch(1, "pid", "start");
  EXPECT_TRUE(f.session->onSample(s.next()).roles.empty());
  EXPECT_EQ(f.session->role(), ControlRole::Active);
}

TEST(WriterStrength, OneWriterIsStrongOnlyWhenInChargeOfEveryLoopAtTheLowestClaim) {
  Fixture r1, r2;
  WriterStrength none(7);
  none.add(r1.session->ownership());
  EXPECT_EQ(none.value(), 7);  // standby: the priority
  r1.session->onEpoch(3, "pid", "start");
  r2.session->onEpoch(5, "pid", "start");
  WriterStrength both(7);
  both.add(r1.session->ownership());
  both.add(r2.session->ownership());
  EXPECT_EQ(both.value(), 1000 + 2 * 3);
  r2.session->onEpoch(6, "smc", "swap");
  WriterStrength one(7);
  one.add(r1.session->ownership());
  one.add(r2.session->ownership());
  EXPECT_EQ(one.value(), 7);
}

TEST(ControlSession, ALawThatThrowsInUpdateFaultsAndStopsCommandingUntilAnEpochNamesIt) {
  Fixture f(RecordingLaw::Failure::ThrowOnUpdate);
  Stream s;
  f.session->onEpoch(1, "pid", "start");
  const Answer a = f.session->onSample(s.next());
  EXPECT_EQ(a.kind, Answer::Kind::Faulted);
  EXPECT_FALSE(a.command);
  EXPECT_EQ(a.fault, "the law diverged");
  ASSERT_EQ(a.roles.size(), 1u);
  EXPECT_EQ(a.roles[0].before, ControlRole::Active);
  EXPECT_EQ(a.roles[0].after, ControlRole::Fault);
  EXPECT_EQ(f.session->role(), ControlRole::Fault);
  EXPECT_FALSE(f.session->ownership().claim().has_value());
  // The law recovers; FAULT still sends nothing but keeps the law's state current.
  f.law->fail(RecordingLaw::Failure::None);
  const Answer b = f.session->onSample(s.next());
  EXPECT_EQ(b.kind, Answer::Kind::Answered);
  EXPECT_FALSE(b.command);
  EXPECT_EQ(f.session->lastSeq(), 1u);
  f.session->onEpoch(2, "pid", "operator");
  EXPECT_TRUE(f.session->onSample(s.next()).command);
}

TEST(ControlSession, ALawThatReturnsANonFiniteInputFaultsAndNothingIsSent) {
  Fixture f(RecordingLaw::Failure::NonFiniteOutput);
  Stream s;
  const Answer a = f.session->onSample(s.next());
  EXPECT_EQ(a.kind, Answer::Kind::Faulted);
  EXPECT_FALSE(a.command);
  EXPECT_NE(a.fault.find("u = nan"), std::string::npos) << a.fault;
  EXPECT_EQ(f.session->role(), ControlRole::Fault);
  EXPECT_DOUBLE_EQ(f.session->lastU(), 0.0);  // the status never reports the non-finite output
}

TEST(ControlSession, ALawThatCannotStartFaultsAndTriesAgainOnTheNextSample) {
  Fixture f(RecordingLaw::Failure::ThrowOnActivate);
  Stream s;
  const Answer a = f.session->onSample(s.next());
  EXPECT_EQ(a.kind, Answer::Kind::Faulted);
  EXPECT_EQ(a.fault, "C_A is not finite");
  EXPECT_FALSE(f.session->activated());
  EXPECT_EQ(f.take(), (Calls{"activate"}));
  // A second fault: set again (the status is published again), no change of role.
  const Answer b = f.session->onSample(s.next());
  ASSERT_EQ(b.roles.size(), 1u);
  EXPECT_FALSE(b.roles[0].changed());
  f.law->fail(RecordingLaw::Failure::None);
  const Answer c = f.session->onSample(s.next());
  EXPECT_EQ(c.activation, Activation::First);
  EXPECT_FALSE(c.command);  // still FAULT: only an epoch restores a role
}

TEST(ControlSession, FailoverThenFaultInOneSampleReportsBothChangesInOrder) {
  Fixture f(RecordingLaw::Failure::None);
  Stream s;
  f.session->onSample(s.next());
  f.law->fail(RecordingLaw::Failure::ThrowOnUpdate);
  s.appliedBy("pid", 0);
  const Answer a = f.session->onSample(s.next());
  ASSERT_EQ(a.roles.size(), 2u);
  EXPECT_EQ(a.roles[0].after, ControlRole::Active);
  EXPECT_EQ(a.roles[1].after, ControlRole::Fault);
}

TEST(ControlSession, ABadConfigurationIsRefusedNamingTheField) {
  Journal j;
  try {
    ControlSession bad(SessionConfig{"pid", 0.0, 3.0}, std::make_unique<RecordingLaw>(j));
    FAIL() << "period 0 accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("period [min] = 0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ControlSession(SessionConfig{"pid", kPeriod, 0.5}, std::make_unique<RecordingLaw>(j)), ParameterError);
  EXPECT_THROW(ControlSession(SessionConfig{"", kPeriod, 3.0}, std::make_unique<RecordingLaw>(j)), ParameterError);
  EXPECT_THROW(ControlSession(SessionConfig{"pid", kPeriod, 3.0}, nullptr), ParameterError);
}

}  // namespace
}  // namespace cstr

// The one rule the session, the supervisor, the re-execution and the audit share.
TEST(PlantSequence, ARestartIsAStepBackOfMoreThan100AndASmallerOneIsAReorderedSample) {
  EXPECT_FALSE(cstr::plantRestarted(500, 501));
  EXPECT_FALSE(cstr::plantRestarted(500, 500));  // repeated
  EXPECT_FALSE(cstr::plantRestarted(500, 400));  // 100 back: reordered, at the limit
  EXPECT_TRUE(cstr::plantRestarted(500, 399));
  EXPECT_TRUE(cstr::plantRestarted(500, 0));
  EXPECT_FALSE(cstr::plantRestarted(50, 0));  // a restart inside the first 100 samples looks reordered
}
