#pragma once
// The remote endpoints one of our endpoints is matched with, by GUID, so that a service can ask
// whether a given participant's counterpart is among them: the controller asks whether the plant,
// whose measurements it hears, has matched its command writer (cstr/pairing_watch.hpp). Filled on
// Fast DDS's listener thread, read on the service's loop thread.
#include <array>
#include <cstdint>
#include <mutex>
#include <set>
#include <utility>

#include "cstr/dds/writer_directory.hpp"

namespace cstr::dds {

using ParticipantPrefix = std::array<uint8_t, 12>;

/// The participant part of an endpoint's GUID.
inline ParticipantPrefix participantOf(const WriterGuid& guid) noexcept {
  ParticipantPrefix p{};
  for (std::size_t i = 0; i < p.size(); ++i) p[i] = guid[i];
  return p;
}

class MatchedPeers {
 public:
  /// `local` tells our endpoints apart: Writer::setStrength replaces its writer, and the old
  /// one's matches end with it (forget), whether or not Fast DDS reports them unmatched.
  void matched(const void* local, const WriterGuid& remote);
  void unmatched(const void* local, const WriterGuid& remote);
  void forget(const void* local);
  [[nodiscard]] bool with(const ParticipantPrefix& participant) const;
  /// Every participant `other` is matched with is matched with `local` too.
  [[nodiscard]] bool covers(const void* local, const void* other) const;

 private:
  mutable std::mutex mutex_;
  std::set<std::pair<const void*, WriterGuid>> pairs_;
};

}  // namespace cstr::dds
