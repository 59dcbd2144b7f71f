// PairingWatch: a peer heard one way only is a lost pairing after the grace, and not before;
// each rejoin doubles the wait up to its bound, and a pairing that holds resets it.
#include "cstr/pairing_watch.hpp"

#include <gtest/gtest.h>

#include "cstr/validation.hpp"

namespace {
using cstr::PairingRules;
using cstr::PairingWatch;

TEST(PairingWatch, APairThatMatchesOrAPeerNotHeardIsNeverLost) {
  PairingWatch w({8.0, 60.0});
  for (int k = 0; k <= 10000; ++k) EXPECT_FALSE(w.update(k * 0.01, true, true));            // 100 s paired
  for (int k = 0; k <= 10000; ++k) EXPECT_FALSE(w.update(100.0 + k * 0.01, false, false));  // no peer
  EXPECT_EQ(w.oneWayFor(200.0), 0.0);
  EXPECT_EQ(w.rejoins(), 0);
}

TEST(PairingWatch, OneWayForTheGraceIsLostAndNotASampleEarlier) {
  PairingWatch w({8.0, 60.0});
  EXPECT_FALSE(w.update(10.0, true, false));  // heard, not yet matched: the clock starts
  EXPECT_FALSE(w.update(17.99, true, false));
  EXPECT_NEAR(w.oneWayFor(17.99), 7.99, 1e-12);
  EXPECT_TRUE(w.update(18.0, true, false));
}

TEST(PairingWatch, AMatchOrASilentPeerWithinTheGraceStartsTheClockAgain) {
  PairingWatch w({8.0, 60.0});
  EXPECT_FALSE(w.update(0.0, true, false));
  EXPECT_FALSE(w.update(7.0, true, true));     // matched late, as a busy host does
  EXPECT_FALSE(w.update(7.5, true, false));    // unmatched again (the writer replaced)
  EXPECT_FALSE(w.update(15.0, true, false));   // 7.5 s one way: within the grace
  EXPECT_FALSE(w.update(15.1, false, false));  // the peer itself went (a plant restarting)
  EXPECT_FALSE(w.update(16.0, true, false));
  EXPECT_FALSE(w.update(23.9, true, false));
  EXPECT_TRUE(w.update(24.0, true, false));
}

TEST(PairingWatch, EachRejoinDoublesTheWaitUpToItsBoundAndAPairingThatHoldsResetsIt) {
  PairingWatch w({8.0, 30.0});
  double t = 0.0;
  auto lostAfter = [&] {  // seconds of one-way pairing until the verdict
    const double start = t;
    while (!w.update(t, true, false)) t += 0.5;
    w.rejoined();
    const double took = t - start;
    t += 0.5;
    return took;
  };
  EXPECT_DOUBLE_EQ(lostAfter(), 8.0);
  EXPECT_DOUBLE_EQ(lostAfter(), 16.0);
  EXPECT_DOUBLE_EQ(lostAfter(), 30.0);  // 32 capped at the bound
  EXPECT_DOUBLE_EQ(lostAfter(), 30.0);
  EXPECT_EQ(w.rejoins(), 4);
  EXPECT_FALSE(w.update(t, true, true));  // the new participant paired
  t += 1.0;
  EXPECT_DOUBLE_EQ(lostAfter(), 8.0);
}

TEST(PairingWatch, RulesOutOfRangeAreRefusedNamingTheField) {
  for (const auto& [rules, field] :
       {std::pair{PairingRules{0.0, 60.0}, "grace_s"}, std::pair{PairingRules{8.0, -1.0}, "max_grace_s"}}) {
    try {
      PairingWatch w(rules);
      FAIL() << field << " out of range was accepted";
    } catch (const cstr::ParameterError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
}

TEST(PairingWatch, ABoundBelowTheGraceIsTheGrace) {
  PairingWatch w({20.0, 5.0});  // --pairing-grace 20 with the default bound of 60 s is fine too
  EXPECT_TRUE(w.update(0.0, true, false) || w.update(20.0, true, false));
  w.rejoined();
  EXPECT_DOUBLE_EQ(w.grace(), 20.0);
}

}  // namespace
