#pragma once
// The loop's enums and their names, one table each: the operator's spelling ("failsafe", in
// replies, logs, metrics labels and the HMI) and the historian's record spelling ("FAILSAFE",
// stored in every database written so far, so it cannot change). The DDS layer maps the wire
// enums onto these (cstr/dds/wire_names.hpp); the audit reads the record's spelling back with
// parseRecord. No DDS.
#include <array>
#include <cstddef>
#include <optional>
#include <string_view>

namespace cstr {

enum class PlantMode { Normal, FailSafe, Starting };
enum class ControlRole { Standby, Active, Fault };
/// The wire Severity's values (info 0 .. critical 3), the AlarmBook's severity scale.
enum class EventSeverity : int { Info = 0, Warning = 1, Alarm = 2, Critical = 3 };

template <class Enum>
struct EnumName {
  Enum value;
  std::string_view name;    // lower case: replies, logs, metrics, HMI
  std::string_view record;  // upper case: the historian's rows
};

inline constexpr std::array<EnumName<PlantMode>, 3> kPlantModeNames{{
    {PlantMode::Normal, "normal", "NORMAL"},
    {PlantMode::FailSafe, "failsafe", "FAILSAFE"},
    {PlantMode::Starting, "starting", "STARTING"},
}};
inline constexpr std::array<EnumName<ControlRole>, 3> kControlRoleNames{{
    {ControlRole::Standby, "standby", "STANDBY"},
    {ControlRole::Active, "active", "ACTIVE"},
    {ControlRole::Fault, "fault", "FAULT"},
}};
inline constexpr std::array<EnumName<EventSeverity>, 4> kEventSeverityNames{{
    {EventSeverity::Info, "info", "INFO"},
    {EventSeverity::Warning, "warning", "WARNING"},
    {EventSeverity::Alarm, "alarm", "ALARM"},
    {EventSeverity::Critical, "critical", "CRITICAL"},
}};

namespace detail {
constexpr const auto& namesOf(PlantMode) noexcept { return kPlantModeNames; }
constexpr const auto& namesOf(ControlRole) noexcept { return kControlRoleNames; }
constexpr const auto& namesOf(EventSeverity) noexcept { return kEventSeverityNames; }
template <class Enum>
constexpr const EnumName<Enum>* find(Enum v) noexcept {
  for (const auto& n : namesOf(v))
    if (n.value == v) return &n;
  return nullptr;
}
}  // namespace detail

/// The operator's spelling; "unknown" outside the table (a value cast from a hostile number).
template <class Enum>
constexpr std::string_view toString(Enum v) noexcept requires requires {
  detail::namesOf(v);
}
{
  const auto* n = detail::find(v);
  return n ? n->name : "unknown";
}
/// The record's spelling; "?" outside the table, as the historian always wrote it.
template <class Enum>
constexpr std::string_view recordName(Enum v) noexcept requires requires {
  detail::namesOf(v);
}
{
  const auto* n = detail::find(v);
  return n ? n->record : "?";
}
/// Either spelling; nullopt when it is neither (a record's "?").
template <class Enum>
constexpr std::optional<Enum> parseEnum(std::string_view s) noexcept requires requires {
  detail::namesOf(Enum{});
}
{
  for (const auto& n : detail::namesOf(Enum{}))
    if (s == n.name || s == n.record) return n.value;
  return std::nullopt;
}

}  // namespace cstr
