// SilenceWatch: a stream heard and then quiet is reported when the silence begins, while it lasts
// and when it ends; a stream never heard is not silent.
#include "cstr/silence_watch.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "cstr/validation.hpp"

namespace {
using cstr::SilenceReport;
using cstr::SilenceRules;
using cstr::SilenceWatch;

TEST(SilenceWatch, AStreamNeverHeardIsNotSilent) {
  SilenceWatch w({5.0, 2.0});
  EXPECT_FALSE(w.update(0.0));
  EXPECT_FALSE(w.update(3600.0));  // a recorder that starts long before the plant
  EXPECT_FALSE(w.silent());
}

TEST(SilenceWatch, ASilenceBeyondTheLimitIsReportedThenRepeatedThenEndedWithItsLength) {
  SilenceWatch w({5.0, 2.0});
  for (int k = 0; k <= 1000; ++k) {  // 10 s of samples at 100 Hz, each followed by an update
    w.heard(k * 0.01);
    EXPECT_FALSE(w.update(k * 0.01));
  }
  EXPECT_FALSE(w.update(15.0));  // 5.0 s since the last sample at 10.0: not yet beyond the limit
  auto r = w.update(15.01);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, SilenceReport::Kind::Began);
  EXPECT_NEAR(r->silent_s, 5.01, 1e-9);
  EXPECT_TRUE(w.silent());
  EXPECT_FALSE(w.update(16.0));  // within the repeat interval
  r = w.update(17.01);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, SilenceReport::Kind::Lasts);
  EXPECT_NEAR(r->silent_s, 7.01, 1e-9);
  w.heard(18.5);  // heard again: the hole ran from 10.0 to 18.5
  r = w.update(18.5);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, SilenceReport::Kind::Ended);
  EXPECT_NEAR(r->silent_s, 8.5, 1e-9);
  EXPECT_FALSE(w.silent());
  EXPECT_FALSE(w.update(20.0));  // 1.5 s after the sample: quiet, but within the limit
}

TEST(SilenceWatch, ASecondSilenceIsMeasuredFromItsOwnLastSample) {
  SilenceWatch w({1.0, 10.0});
  w.heard(0.0);
  ASSERT_TRUE(w.update(1.5));
  w.heard(2.0);
  ASSERT_EQ(w.update(2.0)->kind, SilenceReport::Kind::Ended);
  w.heard(3.0);
  EXPECT_FALSE(w.update(3.9));
  const auto r = w.update(4.2);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, SilenceReport::Kind::Began);
  EXPECT_NEAR(r->silent_s, 1.2, 1e-9);
}

TEST(SilenceWatch, RulesThatCannotWorkAreRefusedByName) {
  EXPECT_THROW(SilenceWatch({0.0, 2.0}), cstr::ParameterError);
  EXPECT_THROW(SilenceWatch({5.0, -1.0}), cstr::ParameterError);
  try {
    SilenceWatch w({std::numeric_limits<double>::quiet_NaN(), 2.0});
    FAIL() << "a NaN limit was accepted";
  } catch (const cstr::ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("limit_s"), std::string::npos) << e.what();
  }
}
}  // namespace
