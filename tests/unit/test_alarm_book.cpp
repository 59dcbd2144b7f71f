// AlarmBook: ISA-18.2 states, on-delay, acknowledgement and chattering.
#include <gtest/gtest.h>

#include <cmath>

#include "cstr/alarm_book.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

using Kind = AlarmChange::Kind;

TEST(AlarmBook, AConditionShorterThanItsOnDelayIsNoAlarm) {
  AlarmBook b;
  const AlarmRules rules{0.5, 10.0};
  for (double t = 0.0; t < 0.45; t += 0.01) EXPECT_FALSE(b.update("measurement.silent", true, 2, "x", t, 0, rules));
  EXPECT_FALSE(b.update("measurement.silent", false, 2, "x", 0.46, 0, rules));
  EXPECT_TRUE(b.standing().empty());
  // Held past the delay it is raised once.
  std::optional<AlarmChange> c;
  for (double t = 1.0; t < 1.6 && !c; t += 0.01) c = b.update("measurement.silent", true, 2, "x", t, 7, rules);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->kind, Kind::Raised);
  EXPECT_NEAR(c->alarm.raised_s, 1.5, 0.011);
  EXPECT_STREQ(c->alarm.state(), "active-unacked");
}

TEST(AlarmBook, AClearedAlarmStandsUntilAcknowledgedAndAnAcknowledgedOneGoesWhenItClears) {
  AlarmBook b;
  ASSERT_EQ(b.update("plant.failsafe", true, 2, "fs", 0.0, 1)->kind, Kind::Raised);
  const auto cleared = b.update("plant.failsafe", false, 2, "fs", 1.0, 2);
  ASSERT_TRUE(cleared);
  EXPECT_EQ(cleared->kind, Kind::Cleared);
  ASSERT_EQ(b.standing().size(), 1u);
  EXPECT_STREQ(b.standing()[0].state(), "cleared-unacked");
  const auto ack = b.acknowledge(std::to_string(b.standing()[0].id), "alice", 2.0);
  ASSERT_TRUE(ack);
  EXPECT_EQ(ack->kind, Kind::Removed);
  EXPECT_EQ(ack->alarm.acknowledged_by, "alice");
  EXPECT_TRUE(b.standing().empty());

  ASSERT_EQ(b.update("no-controller", true, 3, "none", 3.0, 3)->kind, Kind::Raised);
  EXPECT_EQ(b.acknowledge("no-controller", "bob", 3.5)->kind, Kind::Acknowledged);
  EXPECT_STREQ(b.standing()[0].state(), "active-acked");
  EXPECT_EQ(b.update("no-controller", false, 3, "none", 4.0, 4)->kind, Kind::Removed);
  EXPECT_TRUE(b.standing().empty());
  EXPECT_FALSE(b.acknowledge("no-controller", "bob", 5.0));
  EXPECT_FALSE(b.acknowledge("42", "bob", 5.0));
}

TEST(AlarmBook, AChatteringConditionIsOneAlarmWithACountAndFewAnnouncements) {
  AlarmBook b;
  int announced = 0;
  for (int i = 0; i < 500; ++i) {  // on and off every 20 ms for 10 s
    const double t = i * 0.02;
    if (b.update("plant.failsafe", i % 2 == 0, 2, "fs", t, static_cast<uint64_t>(i))) ++announced;
  }
  ASSERT_EQ(b.standing().size(), 1u);
  EXPECT_EQ(b.standing()[0].count, 250u);
  EXPECT_LE(announced, 3);  // raised, cleared once, at most one repeat in 10 s
  // Once it settles, the held-back clear is announced.
  const auto later = b.flush(30.0);
  ASSERT_EQ(later.size(), 1u);
  EXPECT_EQ(later[0].kind, Kind::Cleared);
  EXPECT_EQ(later[0].alarm.count, 250u);
  // A new activation needs a new acknowledgement.
  b.acknowledge("plant.failsafe", "alice", 31.0);
  EXPECT_TRUE(b.standing().empty());
}

TEST(AlarmBook, ALatchedAlarmIsRaisedClearedAndStandsUntilAcknowledged) {
  AlarmBook b;
  const auto c = b.latch("active.dead", 2, "pid died; hybrid took over", 0.0, 10);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->kind, Kind::Raised);
  EXPECT_STREQ(c->alarm.state(), "cleared-unacked");
  EXPECT_FALSE(b.active("active.dead"));
  EXPECT_FALSE(b.latch("active.dead", 2, "hybrid died; pid took over", 1.0, 20));  // counted, not announced
  EXPECT_EQ(b.find("active.dead")->count, 2u);
  EXPECT_EQ(b.find("active.dead")->text, "hybrid died; pid took over");
  EXPECT_EQ(b.acknowledge("active.dead", "op", 2.0)->kind, Kind::Removed);
}

TEST(AlarmBook, TheNumberOfCodesIsBounded) {
  AlarmBook b;
  for (std::size_t i = 0; i < 2 * AlarmBook::kMaxCodes; ++i) b.update("c" + std::to_string(i), true, 1, "x", 0.0, 0);
  EXPECT_EQ(b.standing().size(), AlarmBook::kMaxCodes);
}

TEST(AlarmBook, ALevelAlarmRisesAboveItsLimitAndClearsOnlyBelowItsDeadband) {
  AlarmBook b;
  const double limit = 0.05, deadband = 0.01;
  EXPECT_FALSE(b.updateLevel("loop.deviation", 0.05, limit, deadband, 2, "dev", 0.0, 0));  // at the limit: not above
  const auto raised = b.updateLevel("loop.deviation", 0.051, limit, deadband, 2, "dev", 1.0, 1);
  ASSERT_TRUE(raised);
  EXPECT_EQ(raised->kind, Kind::Raised);
  // Inside the deadband it stands, however the value wanders there.
  for (int i = 0; i < 100; ++i) {
    const double v = 0.0405 + 0.0095 * ((i % 2 == 0) ? 1.0 : 0.0);
    EXPECT_FALSE(b.updateLevel("loop.deviation", v, limit, deadband, 2, "dev", 2.0 + i, 2));
    EXPECT_TRUE(b.active("loop.deviation"));
  }
  EXPECT_FALSE(b.updateLevel("loop.deviation", std::nan(""), limit, deadband, 2, "dev", 200.0, 3));
  EXPECT_TRUE(b.active("loop.deviation"));
  const auto cleared = b.updateLevel("loop.deviation", 0.0399, limit, deadband, 2, "dev", 300.0, 4);
  ASSERT_TRUE(cleared);
  EXPECT_EQ(cleared->kind, Kind::Cleared);
  // Back inside the deadband from below it stays clear: rising needs the limit itself.
  EXPECT_FALSE(b.updateLevel("loop.deviation", 0.049, limit, deadband, 2, "dev", 301.0, 5));
  EXPECT_FALSE(b.active("loop.deviation"));
}

TEST(AlarmBook, ALevelAlarmKeepsItsOnDelayAndRefusesANegativeDeadband) {
  AlarmBook b;
  const AlarmRules rules{0.5, 10.0};
  // Noise across the limit, never below the deadband: the on-delay runs on without restarting.
  std::optional<AlarmChange> c;
  double t = 0.0;
  for (int i = 0; !c && i < 100; ++i, t += 0.01)
    c = b.updateLevel("x", (i % 2 == 0) ? 1.1 : 0.95, 1.0, 0.1, 1, "x", t, 0, rules);
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->alarm.raised_s, 0.5, 0.011);
  EXPECT_THROW(b.updateLevel("x", 1.0, 1.0, -0.1, 1, "x", 1.0, 0), ParameterError);
  EXPECT_THROW(b.updateLevel("x", 1.0, std::nan(""), 0.1, 1, "x", 1.0, 0), ParameterError);
}

}  // namespace
}  // namespace cstr
