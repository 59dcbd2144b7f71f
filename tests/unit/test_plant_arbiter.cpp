// PlantArbiter: who commands the reactor at each sample, counted in the plant's own samples.
#include <gtest/gtest.h>

#include <string>

#include "cstr/command_gate.hpp"
#include "cstr/ownership_strength.hpp"
#include "cstr/plant_arbiter.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

using Kind = ArbiterDecision::Kind;

// A command from a writer DDS discovered with `strength` (a standby's priority unless told).
CommandOffer command(std::string_view id, uint64_t seq, double u, uint32_t epoch, bool active, int32_t strength = 1,
                     std::optional<std::string> subject = std::nullopt) {
  return CommandOffer{id, seq, u, epoch, active, CommandWriter{strength, subject}};
}

// One plant sample: publish `seq`, let the listed controllers answer it, decide. The supervisor's
// epoch 1 names pid, which writes with the strength that gives it.
struct Loop {
  PlantArbiter arbiter{ArbiterRules{}};
  uint64_t seq = 0;
  Loop() { arbiter.onAuthority(1, "pid"); }
  ArbiterDecision step(std::initializer_list<const char*> answering, uint32_t epoch = 1, double u = 1.0) {
    ++seq;
    for (const char* id : answering) {
      const bool pid = std::string(id) == "pid";
      arbiter.offer(command(id, seq, u, epoch, pid, pid ? ownership::named(1) : 1));
    }
    return arbiter.decide(seq);
  }
};

TEST(PlantArbiter, StartsUntilTheFirstCommandThenAppliesTheOwnerEverySample) {
  Loop l;
  EXPECT_EQ(l.step({}).kind, Kind::Starting);
  const auto d = l.step({"pid"}, 1, 0.8);
  EXPECT_EQ(d.kind, Kind::Apply);
  EXPECT_EQ(d.by, "pid");
  EXPECT_DOUBLE_EQ(d.u, 0.8);
  EXPECT_TRUE(d.replaced.empty());
  for (int i = 0; i < 100; ++i) EXPECT_EQ(l.step({"pid"}).kind, Kind::Apply);
  EXPECT_EQ(l.arbiter.owner(), "pid");
}

TEST(PlantArbiter, AnOwnerLateByFewerThanTheHandOverHoldsItsLastCommandAndKeepsTheLoop) {
  Loop l;
  l.step({"pid"}, 1, 0.7);
  // Fewer samples than the hand-over without the owner while the standby answers: late, not lost.
  for (int i = 0; i + 1 < static_cast<int>(ArbiterRules{}.handover_samples); ++i) {
    const auto d = l.step({"hybrid"}, 1, 2.0);
    EXPECT_EQ(d.kind, Kind::Hold) << i;
    EXPECT_EQ(d.by, "pid");
    EXPECT_DOUBLE_EQ(d.u, 0.7);
  }
  const auto back = l.step({"pid"}, 1, 0.71);
  EXPECT_EQ(back.kind, Kind::Apply);
  EXPECT_EQ(back.by, "pid");
  EXPECT_TRUE(back.replaced.empty());
}

TEST(PlantArbiter, ALostOwnerHandsOverAtTheHandOverSampleToTheStandbyThatAnswers) {
  Loop l;
  l.step({"pid"});
  ArbiterDecision d;
  int samples = 0;
  do {
    d = l.step({"hybrid"}, 1, 1.5);
    ++samples;
  } while (d.kind == Kind::Hold && samples < 10);
  EXPECT_EQ(samples, static_cast<int>(ArbiterRules{}.handover_samples));
  EXPECT_EQ(d.kind, Kind::Apply);
  EXPECT_EQ(d.by, "hybrid");
  EXPECT_EQ(d.replaced, "pid");
  EXPECT_FALSE(d.sanctioned);
  EXPECT_FALSE(d.entered_failsafe);
  // The old owner, back, is now the late one: it does not take the loop back before its new
  // owner is lost in turn.
  EXPECT_EQ(l.step({"pid", "hybrid"}).by, "hybrid");
}

TEST(PlantArbiter, AStallOfTheWholeHostCostsNobodyTheLoop) {
  // No sample is published while the host stalls, so there is no decision to count: after it,
  // the owner's first answer is simply applied.
  Loop l;
  l.step({"pid"});
  ++l.seq;                                                   // the first sample after the stall
  l.arbiter.offer(command("hybrid", l.seq, 2.0, 1, false));  // delivered first: the owner's lease ran out
  l.arbiter.offer(command("pid", l.seq, 1.0, 1, true, ownership::named(1)));
  const auto d = l.arbiter.decide(l.seq);
  EXPECT_EQ(d.kind, Kind::Apply);
  EXPECT_EQ(d.by, "pid");
}

TEST(PlantArbiter, NobodyAnsweringForTheFailSafeSamplesEntersFailSafeOnceAndLeavesOnTheNextCommand) {
  Loop l;
  l.step({"pid"});
  EXPECT_EQ(l.step({}).kind, Kind::Hold);
  EXPECT_EQ(l.step({}).kind, Kind::Hold);
  const auto enter = l.step({});
  EXPECT_EQ(enter.kind, Kind::FailSafe);
  EXPECT_TRUE(enter.entered_failsafe);
  EXPECT_TRUE(l.arbiter.inFailSafe());
  const auto still = l.step({});
  EXPECT_EQ(still.kind, Kind::FailSafe);
  EXPECT_FALSE(still.entered_failsafe);
  const auto resume = l.step({"pid"});
  EXPECT_EQ(resume.kind, Kind::Apply);
  EXPECT_TRUE(resume.left_failsafe);
  EXPECT_TRUE(resume.replaced.empty());
}

TEST(PlantArbiter, ASwapUnderANewerEpochTakesTheLoopAtOnce) {
  PlantArbiter a{ArbiterRules{}};
  a.onAuthority(1, "pid");
  a.offer(command("pid", 1, 1.0, 1, true, ownership::named(1)));
  a.decide(1);
  a.onAuthority(2, "hybrid");
  // named by epoch 2: stronger, so the owner's are not delivered
  EXPECT_EQ(a.offer(command("hybrid", 2, 1.1, 2, true, ownership::named(2))).entitlement, Entitlement::Entitled);
  const auto d = a.decide(2);
  EXPECT_EQ(d.kind, Kind::Apply);
  EXPECT_EQ(d.by, "hybrid");
  EXPECT_EQ(d.replaced, "pid");
  EXPECT_TRUE(d.sanctioned);
}

TEST(PlantArbiter, AStandbyClaimingNoNewerEpochWaitsForTheOwnerToBeLost) {
  PlantArbiter a{ArbiterRules{}};
  a.onAuthority(3, "pid");
  a.offer(command("pid", 1, 1.0, 3, true, ownership::named(3)));
  a.decide(1);
  a.offer(command("hybrid", 2, 4.0, 3, true));  // same epoch: not a swap
  EXPECT_EQ(a.decide(2).by, "pid");
}

TEST(PlantArbiter, RepeatsAndOlderAnswersDoNotProveAControllerAlive) {
  Loop l;
  l.step({"pid"});
  for (int i = 0; i < 3; ++i) l.arbiter.offer(command("pid", l.seq - 1, 1.0, 1, true));  // the same old answer
  EXPECT_EQ(l.arbiter.decide(++l.seq).kind, Kind::Hold);
}

TEST(PlantArbiter, LockStepFailsSafeOnTheFirstUnansweredSample) {
  PlantArbiter a{ArbiterRules{3, 3, true}};
  a.offer(command("pid", 1, 1.0, 0, true));
  EXPECT_TRUE(a.answered(1));
  EXPECT_EQ(a.decide(1).kind, Kind::Apply);
  EXPECT_FALSE(a.answered(2));
  a.offer(command("pid", 1, 1.0, 0, true));  // an answer to the old sample does not count
  const auto d = a.decide(2);
  EXPECT_EQ(d.kind, Kind::FailSafe);
  EXPECT_TRUE(d.entered_failsafe);
}

TEST(PlantArbiter, InventedControllerIdsAreBoundedAndNeverEvictTheOwner) {
  Loop l;
  l.step({"pid"});
  for (int i = 0; i < 1000; ++i) l.arbiter.offer(command("rogue" + std::to_string(i), l.seq, 5.0, 1, false));
  l.arbiter.offer(command("pid", l.seq + 1, 1.0, 1, true, ownership::named(1)));
  const auto d = l.arbiter.decide(++l.seq);
  EXPECT_EQ(d.by, "pid");
  EXPECT_DOUBLE_EQ(d.u, 1.0);
}

// Insiders (docs/reliability.md, "Insiders"): a genuine controller certificate, any strength.
TEST(PlantArbiter, EntitledStrengthFollowsTheSupervisorsNewestEpoch) {
  PlantArbiter a{ArbiterRules{}};
  EXPECT_EQ(a.entitledStrength("pid"), ownership::kMaxPriority);  // no supervisor heard: priorities
  a.onAuthority(4, "pid");
  EXPECT_EQ(a.entitledStrength("pid"), 1008);
  EXPECT_EQ(a.entitledStrength("hybrid"), 1007);
  a.onAuthority(3, "hybrid");  // older: ignored
  EXPECT_EQ(a.named(), "pid");
  EXPECT_EQ(a.authorityEpoch(), 4u);
}

TEST(PlantArbiter, AnInsiderStrongerThanTheEpochAllowsIsNeverAppliedAndTheLoopHolds) {
  Loop l;
  l.step({"pid"}, 1, 0.57);
  // The plant receives only the strongest writer's commands: the insider's, from now on.
  std::vector<ArbiterDecision> after;
  for (int i = 0; i < 10; ++i) {
    ++l.seq;
    const auto v = l.arbiter.offer(command("imc-pid", l.seq, 3.0, 1, true, 5000));
    EXPECT_EQ(v.entitlement, Entitlement::StrengthAbove);
    EXPECT_TRUE(v.alarm);
    EXPECT_EQ(v.allowed_strength, ownership::bystander(1));
    after.push_back(l.arbiter.decide(l.seq));
  }
  for (const auto& d : after) {
    EXPECT_NE(d.by, "imc-pid");
    EXPECT_DOUBLE_EQ(d.u, d.kind == Kind::FailSafe ? 0.0 : 0.57);
  }
  EXPECT_EQ(after[0].kind, Kind::Hold);
  EXPECT_EQ(after[2].kind, Kind::FailSafe);  // held, never seized
  EXPECT_EQ(l.arbiter.owner(), "pid");
}

TEST(PlantArbiter, AStandbyTakesOverByFailoverThenMayRaiseToTheFailoverStrength) {
  Loop l;
  l.step({"pid"});
  for (int i = 0; i < 3; ++i) l.step({"hybrid"});  // pid lost: hybrid (priority 1) takes over
  ASSERT_EQ(l.arbiter.owner(), "hybrid");
  EXPECT_EQ(l.arbiter.entitledStrength("hybrid"), ownership::failover(1));
  ++l.seq;
  EXPECT_EQ(l.arbiter.offer(command("hybrid", l.seq, 1.2, 1, true, ownership::failover(1))).entitlement,
            Entitlement::Entitled);
  EXPECT_EQ(l.arbiter.decide(l.seq).by, "hybrid");
}

TEST(PlantArbiter, ABystanderJumpingToTheFailoverStrengthWhileTheNamedOwnerLivesIsRefused) {
  Loop l;
  l.step({"pid"});
  ++l.seq;
  const auto v = l.arbiter.offer(command("smc", l.seq, 2.0, 1, true, ownership::failover(1)));
  EXPECT_EQ(v.entitlement, Entitlement::StrengthAbove);
  EXPECT_TRUE(v.alarm);
}

TEST(PlantArbiter, ANewerEpochTheSupervisorDidNotGiveIsNotASwap) {
  Loop l;
  l.step({"pid"});
  ++l.seq;
  // Claims epoch 9 at a bystander's strength: entitled to compete, not to swap.
  l.arbiter.offer(command("smc", l.seq, 2.0, 9, true));
  l.arbiter.offer(command("pid", l.seq, 1.0, 1, true, ownership::named(1)));
  EXPECT_EQ(l.arbiter.decide(l.seq).by, "pid");
}

TEST(PlantArbiter, ACommandAheadOfTheEpochWaitsQuietlyForTheSupervisorsSample) {
  Loop l;
  l.step({"pid"});
  ++l.seq;
  // hybrid heard epoch 2 before the plant did.
  auto v = l.arbiter.offer(command("hybrid", l.seq, 1.1, 2, true, ownership::named(2)));
  EXPECT_EQ(v.entitlement, Entitlement::AheadOfEpoch);
  EXPECT_FALSE(v.alarm);
  EXPECT_EQ(l.arbiter.decide(l.seq).kind, Kind::Hold);
  l.arbiter.onAuthority(2, "hybrid");
  ++l.seq;
  v = l.arbiter.offer(command("hybrid", l.seq, 1.1, 2, true, ownership::named(2)));
  EXPECT_EQ(v.entitlement, Entitlement::Entitled);
  const auto d = l.arbiter.decide(l.seq);
  EXPECT_EQ(d.by, "hybrid");
  EXPECT_TRUE(d.sanctioned);
}

TEST(PlantArbiter, TheOwnerConfirmedByAnEpochNotHeardYetKeepsTheLoop) {
  Loop l;
  l.step({"pid"});
  for (int i = 0; i < 3; ++i) l.step({"hybrid"});  // failover to hybrid under epoch 1
  ASSERT_EQ(l.arbiter.owner(), "hybrid");
  // The supervisor confirms hybrid with epoch 2; hybrid heard it first and writes at 1004.
  ++l.seq;
  const auto v = l.arbiter.offer(command("hybrid", l.seq, 1.3, 2, true, ownership::named(2)));
  EXPECT_EQ(v.entitlement, Entitlement::Entitled);
  const auto d = l.arbiter.decide(l.seq);
  EXPECT_EQ(d.kind, Kind::Apply);
  EXPECT_EQ(d.by, "hybrid");
  // Anyone else claiming that epoch still waits for it (ACommandAheadOfTheEpoch... above).
  ++l.seq;
  EXPECT_EQ(l.arbiter.offer(command("smc", l.seq, 2.0, 2, true, ownership::named(2))).entitlement,
            Entitlement::AheadOfEpoch);
}

TEST(PlantArbiter, AnEpochThatNeverComesBecomesAnAlarmAfterTheQuietSamples) {
  Loop l;
  l.step({"pid"});
  OfferVerdict v;
  for (uint32_t i = 0; i <= PlantArbiter::kQuietSamples; ++i) {
    ++l.seq;
    v = l.arbiter.offer(command("hybrid", l.seq, 1.1, 2, true, ownership::named(2)));
    if (i + 1 < PlantArbiter::kQuietSamples) {
      EXPECT_FALSE(v.alarm) << i;
    }
    l.arbiter.decide(l.seq);
  }
  EXPECT_EQ(v.entitlement, Entitlement::AheadOfEpoch);
  EXPECT_TRUE(v.alarm);
}

TEST(PlantArbiter, WithSecurityTheCertificateMustNameTheController) {
  Loop l;
  l.arbiter.requireSubjects(true);
  ++l.seq;
  auto v = l.arbiter.offer(command("pid", l.seq, 3.0, 1, true, ownership::named(1), "imc-pid"));
  EXPECT_EQ(v.entitlement, Entitlement::Impersonation);
  EXPECT_TRUE(v.alarm);
  v = l.arbiter.offer(command("pid", l.seq, 3.0, 1, true, ownership::named(1), std::nullopt));
  EXPECT_EQ(v.entitlement, Entitlement::Undiscovered);
  EXPECT_FALSE(v.alarm);
  EXPECT_EQ(l.arbiter.decide(l.seq).kind, Kind::Starting);
  ++l.seq;
  v = l.arbiter.offer(command("pid", l.seq, 0.6, 1, true, ownership::named(1), "pid"));
  EXPECT_EQ(v.entitlement, Entitlement::Entitled);
  EXPECT_EQ(l.arbiter.decide(l.seq).by, "pid");
}

TEST(PlantArbiter, AWriterWithoutDiscoveryDataIsHeldBackNotApplied) {
  PlantArbiter a{ArbiterRules{}};
  CommandOffer o = command("pid", 1, 1.0, 0, true);
  o.writer.strength.reset();
  EXPECT_EQ(a.offer(o).entitlement, Entitlement::Undiscovered);
  EXPECT_EQ(a.decide(1).kind, Kind::Starting);
}

TEST(SlewLimit, ClipsAChangeLargerThanTheLimitInEitherDirectionAndPassesTheRest) {
  const SlewLimit slew{0.5};
  EXPECT_DOUBLE_EQ(slew.apply(3.0, 0.571), 1.071);  // the insider's step, one sample's worth of it
  EXPECT_DOUBLE_EQ(slew.apply(0.0, 0.571), 0.071);
  EXPECT_DOUBLE_EQ(slew.apply(0.9, 0.571), 0.9);
  EXPECT_DOUBLE_EQ(slew.apply(1.071, 0.571), 1.071);      // exactly the limit passes
  EXPECT_DOUBLE_EQ(SlewLimit{0.0}.apply(5.0, 0.0), 5.0);  // 0 = no limit
}

TEST(PlantArbiter, RulesOutOfRangeAreRefusedNamingTheField) {
  try {
    PlantArbiter a{ArbiterRules{0, 3, false}};
    FAIL() << "accepted handover_samples = 0";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("handover_samples"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cstr
