// PlantArbiter: who commands the reactor at each sample, counted in the plant's own samples.
#include <gtest/gtest.h>

#include <string>

#include "cstr/plant_arbiter.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

using Kind = ArbiterDecision::Kind;

// One plant sample: publish `seq`, let the listed controllers answer it, decide.
struct Loop {
  PlantArbiter arbiter{ArbiterRules{}};
  uint64_t seq = 0;
  ArbiterDecision step(std::initializer_list<const char*> answering, uint32_t epoch = 1, double u = 1.0) {
    ++seq;
    for (const char* id : answering) arbiter.offer(id, seq, u, epoch, std::string(id) == "pid");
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
  // Two samples without the owner while the standby answers: late, not lost.
  for (int i = 0; i < 2; ++i) {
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
  EXPECT_EQ(samples, 3);  // handover_samples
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
  ++l.seq;  // the first sample after the stall
  l.arbiter.offer("hybrid", l.seq, 2.0, 1, false);  // delivered first: the owner's lease ran out
  l.arbiter.offer("pid", l.seq, 1.0, 1, true);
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
  a.offer("pid", 1, 1.0, 1, true);
  a.decide(1);
  a.offer("hybrid", 2, 1.1, 2, true);  // named by epoch 2: stronger, so the owner's are not delivered
  const auto d = a.decide(2);
  EXPECT_EQ(d.kind, Kind::Apply);
  EXPECT_EQ(d.by, "hybrid");
  EXPECT_EQ(d.replaced, "pid");
  EXPECT_TRUE(d.sanctioned);
}

TEST(PlantArbiter, AStandbyClaimingNoNewerEpochWaitsForTheOwnerToBeLost) {
  PlantArbiter a{ArbiterRules{}};
  a.offer("pid", 1, 1.0, 3, true);
  a.decide(1);
  a.offer("hybrid", 2, 4.0, 3, true);  // same epoch: not a swap
  EXPECT_EQ(a.decide(2).by, "pid");
}

TEST(PlantArbiter, RepeatsAndOlderAnswersDoNotProveAControllerAlive) {
  Loop l;
  l.step({"pid"});
  for (int i = 0; i < 3; ++i) l.arbiter.offer("pid", l.seq - 1, 1.0, 1, true);  // the same old answer
  EXPECT_EQ(l.arbiter.decide(++l.seq).kind, Kind::Hold);
}

TEST(PlantArbiter, LockStepFailsSafeOnTheFirstUnansweredSample) {
  PlantArbiter a{ArbiterRules{3, 3, true}};
  a.offer("pid", 1, 1.0, 1, true);
  EXPECT_TRUE(a.answered(1));
  EXPECT_EQ(a.decide(1).kind, Kind::Apply);
  EXPECT_FALSE(a.answered(2));
  a.offer("pid", 1, 1.0, 1, true);  // an answer to the old sample does not count
  const auto d = a.decide(2);
  EXPECT_EQ(d.kind, Kind::FailSafe);
  EXPECT_TRUE(d.entered_failsafe);
}

TEST(PlantArbiter, InventedControllerIdsAreBoundedAndNeverEvictTheOwner) {
  Loop l;
  l.step({"pid"});
  for (int i = 0; i < 1000; ++i) l.arbiter.offer("rogue" + std::to_string(i), l.seq, 5.0, 1, false);
  l.arbiter.offer("pid", l.seq + 1, 1.0, 1, true);
  const auto d = l.arbiter.decide(++l.seq);
  EXPECT_EQ(d.by, "pid");
  EXPECT_DOUBLE_EQ(d.u, 1.0);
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
