#pragma once
// The names of the wire enums, in one table each: the operator's spelling ("failsafe", in JSON
// replies, logs, metrics labels and the HMI) and the historian's record spelling ("FAILSAFE",
// stored in every database written so far, so it cannot change).
#include <array>
#include <optional>
#include <string_view>

#include "ControllerStatus.h"
#include "Event.h"
#include "Measurement.h"

namespace cstr::dds::wire {

template <class Enum>
struct Name {
  Enum value;
  const char* name;    // lower case: replies, logs, metrics, HMI
  const char* record;  // upper case: the historian's rows
};

inline constexpr std::array<Name<cstr::msg::PlantMode>, 3> kModes{{
    {cstr::msg::PLANT_NORMAL, "normal", "NORMAL"},
    {cstr::msg::PLANT_FAILSAFE, "failsafe", "FAILSAFE"},
    {cstr::msg::PLANT_STARTING, "starting", "STARTING"},
}};
inline constexpr std::array<Name<cstr::msg::ControllerRole>, 3> kRoles{{
    {cstr::msg::ROLE_STANDBY, "standby", "STANDBY"},
    {cstr::msg::ROLE_ACTIVE, "active", "ACTIVE"},
    {cstr::msg::ROLE_FAULT, "fault", "FAULT"},
}};
inline constexpr std::array<Name<cstr::msg::Severity>, 4> kSeverities{{
    {cstr::msg::SEVERITY_INFO, "info", "INFO"},
    {cstr::msg::SEVERITY_WARNING, "warning", "WARNING"},
    {cstr::msg::SEVERITY_ALARM, "alarm", "ALARM"},
    {cstr::msg::SEVERITY_CRITICAL, "critical", "CRITICAL"},
}};

namespace detail {
template <class Enum, std::size_t N>
constexpr const Name<Enum>* find(const std::array<Name<Enum>, N>& table, Enum v) noexcept {
  for (const auto& n : table)
    if (n.value == v) return &n;
  return nullptr;
}
template <class Enum, std::size_t N>
constexpr std::optional<Enum> parse(const std::array<Name<Enum>, N>& table, std::string_view s) noexcept {
  for (const auto& n : table)
    if (s == n.name || s == n.record) return n.value;
  return std::nullopt;
}
}  // namespace detail

/// "unknown" for a value outside the table (a newer peer's enum, a hostile sample).
constexpr const char* name(cstr::msg::PlantMode v) noexcept {
  const auto* n = detail::find(kModes, v);
  return n ? n->name : "unknown";
}
constexpr const char* name(cstr::msg::ControllerRole v) noexcept {
  const auto* n = detail::find(kRoles, v);
  return n ? n->name : "unknown";
}
constexpr const char* name(cstr::msg::Severity v) noexcept {
  const auto* n = detail::find(kSeverities, v);
  return n ? n->name : "unknown";
}
/// The record's spelling; "?" outside the table, as the historian always wrote it.
constexpr const char* recordName(cstr::msg::PlantMode v) noexcept {
  const auto* n = detail::find(kModes, v);
  return n ? n->record : "?";
}
constexpr const char* recordName(cstr::msg::ControllerRole v) noexcept {
  const auto* n = detail::find(kRoles, v);
  return n ? n->record : "?";
}
constexpr const char* recordName(cstr::msg::Severity v) noexcept {
  const auto* n = detail::find(kSeverities, v);
  return n ? n->record : "?";
}
/// Either spelling; empty when it is neither.
constexpr std::optional<cstr::msg::PlantMode> parseMode(std::string_view s) noexcept {
  return detail::parse(kModes, s);
}
constexpr std::optional<cstr::msg::ControllerRole> parseRole(std::string_view s) noexcept {
  return detail::parse(kRoles, s);
}
constexpr std::optional<cstr::msg::Severity> parseSeverity(std::string_view s) noexcept {
  return detail::parse(kSeverities, s);
}

}  // namespace cstr::dds::wire
