#pragma once
// How the plant's Measurement.seq orders its samples, decided once: for the controller's
// session, the supervisor, the historian's re-execution and the audit. No DDS.
#include <cstdint>

namespace cstr {

/// A plant counts its samples from 0 again when it restarts. A reliable reader can still see a
/// sample repeated or a little out of order (a repair after a hand-over), never 100 back.
inline constexpr uint64_t kPlantRestartSeqDrop = 100;

/// `seq` after `previous` means the plant restarted: its sequence went back by more than
/// kPlantRestartSeqDrop. A smaller step back is a duplicate or reordered sample.
[[nodiscard]] constexpr bool plantRestarted(uint64_t previous, uint64_t seq) noexcept {
  return seq + kPlantRestartSeqDrop < previous;
}

}  // namespace cstr
