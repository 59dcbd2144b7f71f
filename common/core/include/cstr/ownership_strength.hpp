#pragma once
// The ownership strengths of the command writers (docs/architecture.md, "Ownership"), in one
// place: controllers pick theirs by these rules, and the plant refuses a writer stronger than
// the rules allow it (PlantArbiter::entitledStrength, docs/reliability.md, "Insiders").
#include <cstdint>

namespace cstr::ownership {

/// Standby priorities are 1..kMaxPriority: below every controller an epoch has named.
inline constexpr int32_t kMaxPriority = 999;
inline constexpr int32_t kActiveBase = 1000;
/// Epochs beyond this saturate (a supervisor would need a swap per second for 30 years).
inline constexpr uint32_t kMaxEpoch = 1'000'000;

inline constexpr uint32_t clampEpoch(uint32_t epoch) noexcept { return epoch < kMaxEpoch ? epoch : kMaxEpoch; }

/// Named by epoch E: strictly stronger than every earlier epoch's controller (no ties: Fast DDS
/// would break one by GUID).
inline constexpr int32_t named(uint32_t epoch) noexcept {
  return kActiveBase + 2 * static_cast<int32_t>(clampEpoch(epoch));
}
/// In charge after a failover under epoch E that the supervisor has not confirmed yet: above the
/// failed owner, below the next epoch's controller.
inline constexpr int32_t failover(uint32_t epoch) noexcept { return named(epoch) + 1; }
/// Anyone else while epoch E stands: below the controller it names, so never its owner by DDS
/// ownership while that controller is alive (stale epochs' strengths and priorities fit).
inline constexpr int32_t bystander(uint32_t epoch) noexcept { return named(epoch) - 1; }

static_assert(bystander(0) == kMaxPriority, "with no epoch, priorities are the ceiling");

}  // namespace cstr::ownership
