// The C_Af a plant loop publishes: an operator's disturbance when the feed is simulated or written
// to the device, the device's analyser when it measures the feed (no request can set it then),
// and the last good reading through a bad one.
#include <gtest/gtest.h>

#include <limits>

#include "cstr/feed_in_force.hpp"

namespace cstr {
namespace {

using Verdict = FeedInForce::Verdict;

TEST(FeedInForce, ADisturbanceSetsAFeedThatIsNotMeasured) {
  FeedInForce f(10.0, false);
  EXPECT_FALSE(f.measured());
  EXPECT_EQ(f.request(11.0), Verdict::Applied);
  EXPECT_DOUBLE_EQ(f.value(), 11.0);
  EXPECT_EQ(f.request(11.0), Verdict::Unchanged);
  EXPECT_EQ(f.request(150.0), Verdict::OutOfRange);
  EXPECT_EQ(f.request(std::numeric_limits<double>::quiet_NaN()), Verdict::OutOfRange);
  EXPECT_DOUBLE_EQ(f.value(), 11.0);
  // A reading is ignored when the feed is not measured (the simulator's and a written C_Af's).
  f.measure(FieldValue{12.0, Quality::Good});
  EXPECT_DOUBLE_EQ(f.value(), 11.0);
}

TEST(FeedInForce, AMeasuredFeedRefusesEveryDisturbanceAndFollowsTheDevice) {
  FeedInForce f(10.0, true);
  EXPECT_TRUE(f.measured());
  EXPECT_DOUBLE_EQ(f.value(), 10.0);  // the nominal until the first good reading
  f.measure(std::nullopt);            // no answer from the device
  EXPECT_DOUBLE_EQ(f.value(), 10.0);
  f.measure(FieldValue{10.7, Quality::Good});
  EXPECT_DOUBLE_EQ(f.value(), 10.7);
  EXPECT_EQ(f.request(11.0), Verdict::Measured);
  EXPECT_EQ(f.request(10.7), Verdict::Measured);  // even the value it reads: nobody sets it
  EXPECT_EQ(f.request(-1.0), Verdict::OutOfRange);
  EXPECT_DOUBLE_EQ(f.value(), 10.7);
  // Bad readings keep the last good C_Af, never NaN or the bad value.
  f.measure(FieldValue{25.0, Quality::OutOfRange});
  EXPECT_DOUBLE_EQ(f.value(), 10.7);
  f.measure(FieldValue{std::numeric_limits<double>::quiet_NaN(), Quality::NotFinite});
  EXPECT_DOUBLE_EQ(f.value(), 10.7);
  f.measure(FieldValue{11.2, Quality::Good});
  EXPECT_DOUBLE_EQ(f.value(), 11.2);
}

}  // namespace
}  // namespace cstr
