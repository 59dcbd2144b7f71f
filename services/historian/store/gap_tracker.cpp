#include "store/gap_tracker.hpp"

namespace cstr::historian {

std::string_view toString(GapKind k) noexcept {
  switch (k) {
    case GapKind::Loss: return "loss";
    case GapKind::Outage: return "outage";
    case GapKind::Join: return "join";
    case GapKind::NotOwner: return "not_owner";
  }
  return "?";
}

SequenceState SequenceState::restored(uint64_t frontier) {
  SequenceState s;
  s.frontier_ = frontier;
  s.known_ = true;
  return s;
}

bool SequenceState::receive(uint64_t seq, uint64_t owner_tag, bool this_run) {
  if (known_ && seq <= frontier_) return false;
  const bool added = pending_.emplace(seq, Received{owner_tag, this_run, outage_}).second;
  if (added) outage_ = false;
  return added;
}

std::vector<SequenceGap> SequenceState::settle() {
  std::vector<SequenceGap> gaps;
  for (const auto& [seq, r] : pending_) {
    const uint64_t prev = known_ ? frontier_ : 0;
    if (seq > prev + 1) {
      // A hole with the previous run on either side spans the restart: an outage.
      const GapKind kind = !known_                                                   ? GapKind::Join
                           : !at_frontier_.this_run || !r.this_run || r.after_outage ? GapKind::Outage
                           : r.owner_tag != at_frontier_.owner_tag                   ? GapKind::NotOwner
                                                                                     : GapKind::Loss;
      gaps.push_back({prev + 1, seq - 1, kind});
    }
    known_ = true;
    frontier_ = seq;
    at_frontier_ = r;
  }
  pending_.clear();
  return gaps;
}

}  // namespace cstr::historian
