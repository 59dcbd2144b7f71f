#include "cstr/dds/matched_peers.hpp"

#include <algorithm>

namespace cstr::dds {

void MatchedPeers::matched(const void* local, const WriterGuid& remote) {
  std::lock_guard<std::mutex> l(mutex_);
  pairs_.emplace(local, remote);
}

void MatchedPeers::unmatched(const void* local, const WriterGuid& remote) {
  std::lock_guard<std::mutex> l(mutex_);
  pairs_.erase({local, remote});
}

void MatchedPeers::forget(const void* local) {
  std::lock_guard<std::mutex> l(mutex_);
  for (auto it = pairs_.begin(); it != pairs_.end();) it = it->first == local ? pairs_.erase(it) : std::next(it);
}

bool MatchedPeers::with(const ParticipantPrefix& participant) const {
  std::lock_guard<std::mutex> l(mutex_);
  return std::any_of(pairs_.begin(), pairs_.end(),
                     [&](const auto& p) { return participantOf(p.second) == participant; });
}

bool MatchedPeers::covers(const void* local, const void* other) const {
  std::lock_guard<std::mutex> l(mutex_);
  std::set<ParticipantPrefix> ours;
  for (const auto& [endpoint, remote] : pairs_)
    if (endpoint == local) ours.insert(participantOf(remote));
  return std::all_of(pairs_.begin(), pairs_.end(),
                     [&](const auto& p) { return p.first != other || ours.count(participantOf(p.second)) != 0; });
}

}  // namespace cstr::dds
