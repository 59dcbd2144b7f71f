// EventThrottle: one event per code and interval, each carrying the occurrences it stands for.
#include "cstr/event_throttle.hpp"

#include <gtest/gtest.h>

namespace {
using cstr::EventThrottle;
using namespace std::chrono_literals;

TEST(EventThrottle, FirstOccurrenceReportsAtOnceThenCountsUntilTheIntervalHasPassed) {
  EventThrottle t(1s);
  const auto t0 = EventThrottle::Clock::time_point{} + 100s;
  EXPECT_EQ(t.occur("command.refused.stale", t0), 1u);
  // 99 more within the second: silent, counted.
  for (int i = 1; i < 100; ++i) EXPECT_FALSE(t.occur("command.refused.stale", t0 + i * 10ms).has_value());
  // The 100th at 1.0 s reports all 100 since the last report: the 99 silent ones and itself.
  EXPECT_EQ(t.occur("command.refused.stale", t0 + 1s), 100u);
  EXPECT_FALSE(t.occur("command.refused.stale", t0 + 1500ms).has_value());
  EXPECT_EQ(t.occur("command.refused.stale", t0 + 2s), 2u);
}

TEST(EventThrottle, CodesAreThrottledIndependently) {
  EventThrottle t(1s);
  const auto t0 = EventThrottle::Clock::time_point{} + 5s;
  EXPECT_EQ(t.occur("command.slew_limited", t0), 1u);
  EXPECT_EQ(t.occur("command.refused.impersonation", t0 + 1ms), 1u);
  EXPECT_FALSE(t.occur("command.slew_limited", t0 + 2ms).has_value());
  EXPECT_EQ(t.occur("command.slew_limited", t0 + 1001ms), 2u);
  EXPECT_FALSE(t.occur("command.refused.impersonation", t0 + 1000ms).has_value());
}

TEST(EventThrottle, ReportsTheFirstOccurrenceEvenAtTheClocksOrigin) {
  // A steady clock may start near zero; "never reported" must not read as "reported at 0".
  EventThrottle t(1s);
  EXPECT_EQ(t.occur("x", EventThrottle::Clock::time_point{}), 1u);
}
}  // namespace
