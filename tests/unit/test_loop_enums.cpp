// The loop's enum names: the record spellings are a contract with every database written so far.
#include <gtest/gtest.h>

#include "cstr/loop_enums.hpp"

namespace cstr {
namespace {

template <class Enum>
void expectRoundTrips(const auto& table) {
  for (const auto& n : table) {
    EXPECT_EQ(toString(n.value), n.name);
    EXPECT_EQ(recordName(n.value), n.record);
    EXPECT_EQ(parseEnum<Enum>(n.name), n.value) << n.name;
    EXPECT_EQ(parseEnum<Enum>(n.record), n.value) << n.record;
  }
}

TEST(LoopEnums, EveryNameAndRecordSpellingParsesBackToItsValue) {
  expectRoundTrips<PlantMode>(kPlantModeNames);
  expectRoundTrips<ControlRole>(kControlRoleNames);
  expectRoundTrips<EventSeverity>(kEventSeverityNames);
}

TEST(LoopEnums, TheRecordSpellingsAreThoseOfTheDatabasesWrittenSoFar) {
  EXPECT_EQ(recordName(PlantMode::Normal), "NORMAL");
  EXPECT_EQ(recordName(PlantMode::FailSafe), "FAILSAFE");
  EXPECT_EQ(recordName(PlantMode::Starting), "STARTING");
  EXPECT_EQ(recordName(ControlRole::Standby), "STANDBY");
  EXPECT_EQ(recordName(ControlRole::Active), "ACTIVE");
  EXPECT_EQ(recordName(ControlRole::Fault), "FAULT");
  EXPECT_EQ(recordName(EventSeverity::Info), "INFO");
  EXPECT_EQ(recordName(EventSeverity::Warning), "WARNING");
  EXPECT_EQ(recordName(EventSeverity::Alarm), "ALARM");
  EXPECT_EQ(recordName(EventSeverity::Critical), "CRITICAL");
  EXPECT_EQ(toString(PlantMode::FailSafe), "failsafe");  // replies, metrics labels, the HMI
}

TEST(LoopEnums, AValueOutsideTheTableHasNoNameAndAnUnknownSpellingNoValue) {
  const auto hostile = static_cast<EventSeverity>(7);  // a wire value cast from a number
  EXPECT_EQ(toString(hostile), "unknown");
  EXPECT_EQ(recordName(hostile), "?");
  EXPECT_FALSE(parseEnum<PlantMode>("?").has_value()) << "the record's spelling of an unknown mode";
  EXPECT_FALSE(parseEnum<PlantMode>("Normal").has_value()) << "spellings are exact";
  EXPECT_FALSE(parseEnum<ControlRole>("").has_value());
  // The severities are ordered: the audit counts ALARM and CRITICAL as alarms by their order.
  EXPECT_LT(EventSeverity::Warning, EventSeverity::Alarm);
  EXPECT_LT(EventSeverity::Alarm, EventSeverity::Critical);
}

}  // namespace
}  // namespace cstr
