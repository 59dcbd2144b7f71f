#pragma once
// The wire enums mapped onto the core's, one table each; their names are the core's
// (cstr/loop_enums.hpp: the operator's spelling and the historian's record spelling).
#include <array>
#include <optional>
#include <string_view>
#include <utility>

#include "ControllerStatus.h"
#include "Event.h"
#include "Measurement.h"
#include "cstr/loop_enums.hpp"

namespace cstr::dds::wire {

inline constexpr std::array<std::pair<cstr::msg::PlantMode, PlantMode>, 3> kModes{{
    {cstr::msg::PLANT_NORMAL, PlantMode::Normal},
    {cstr::msg::PLANT_FAILSAFE, PlantMode::FailSafe},
    {cstr::msg::PLANT_STARTING, PlantMode::Starting},
}};
inline constexpr std::array<std::pair<cstr::msg::ControllerRole, ControlRole>, 3> kRoles{{
    {cstr::msg::ROLE_STANDBY, ControlRole::Standby},
    {cstr::msg::ROLE_ACTIVE, ControlRole::Active},
    {cstr::msg::ROLE_FAULT, ControlRole::Fault},
}};
inline constexpr std::array<std::pair<cstr::msg::Severity, EventSeverity>, 4> kSeverities{{
    {cstr::msg::SEVERITY_INFO, EventSeverity::Info},
    {cstr::msg::SEVERITY_WARNING, EventSeverity::Warning},
    {cstr::msg::SEVERITY_ALARM, EventSeverity::Alarm},
    {cstr::msg::SEVERITY_CRITICAL, EventSeverity::Critical},
}};

namespace detail {
constexpr const auto& tableOf(cstr::msg::PlantMode) noexcept { return kModes; }
constexpr const auto& tableOf(cstr::msg::ControllerRole) noexcept { return kRoles; }
constexpr const auto& tableOf(cstr::msg::Severity) noexcept { return kSeverities; }
constexpr const auto& tableOf(PlantMode) noexcept { return kModes; }
constexpr const auto& tableOf(ControlRole) noexcept { return kRoles; }
constexpr const auto& tableOf(EventSeverity) noexcept { return kSeverities; }
}  // namespace detail

/// The core's value of a wire value; nullopt outside the table (a newer peer's enum, a hostile
/// sample): the caller says what such a value means to it.
template <class Wire>
constexpr auto toCore(Wire v) noexcept -> std::optional<decltype(detail::tableOf(v)[0].second)> {
  for (const auto& [w, c] : detail::tableOf(v))
    if (w == v) return c;
  return std::nullopt;
}
template <class Core>
constexpr auto toWire(Core v) noexcept -> decltype(detail::tableOf(v)[0].first) {
  for (const auto& [w, c] : detail::tableOf(v))
    if (c == v) return w;
  return detail::tableOf(v)[0].first;  // unreachable: every core value is in its table
}

// The wire's values are the core's, name for name (the IDL and loop_enums.hpp agree).
static_assert(toCore(cstr::msg::PLANT_FAILSAFE) == PlantMode::FailSafe);
static_assert(toWire(ControlRole::Fault) == cstr::msg::ROLE_FAULT);
static_assert(toCore(cstr::msg::SEVERITY_CRITICAL) == EventSeverity::Critical);
static_assert(static_cast<int>(cstr::msg::SEVERITY_ALARM) == static_cast<int>(EventSeverity::Alarm));

/// "unknown" for a value outside the table.
template <class Wire>
constexpr std::string_view name(Wire v) noexcept requires requires {
  detail::tableOf(v)[0].first == v;
}
{
  const auto c = toCore(v);
  return c ? cstr::toString(*c) : "unknown";
}
/// The record's spelling; "?" outside the table, as the historian always wrote it.
template <class Wire>
constexpr std::string_view recordName(Wire v) noexcept requires requires {
  detail::tableOf(v)[0].first == v;
}
{
  const auto c = toCore(v);
  return c ? cstr::recordName(*c) : "?";
}
/// Either spelling; empty when it is neither.
constexpr std::optional<cstr::msg::PlantMode> parseMode(std::string_view s) noexcept {
  const auto c = parseEnum<PlantMode>(s);
  return c ? std::optional(toWire(*c)) : std::nullopt;
}
constexpr std::optional<cstr::msg::ControllerRole> parseRole(std::string_view s) noexcept {
  const auto c = parseEnum<ControlRole>(s);
  return c ? std::optional(toWire(*c)) : std::nullopt;
}
constexpr std::optional<cstr::msg::Severity> parseSeverity(std::string_view s) noexcept {
  const auto c = parseEnum<EventSeverity>(s);
  return c ? std::optional(toWire(*c)) : std::nullopt;
}

}  // namespace cstr::dds::wire
