#pragma once
// Gap detection from sequence numbers, one SequenceState per writer (DDS sequence numbers, from 1)
// and per event source of each writer (Event.seq, from 1). Pure logic, no DDS.
//
// A reader hands out a writer's samples instance by instance (loop by loop), not in the writer's
// order, so a jump in sequence numbers proves nothing until the reader is empty. Reliable
// delivery is in order per writer, though: once a sample s was handed out, every earlier one was
// either in the reader's history already or is lost for good. So samples are `receive`d as they
// come, and `settle` is called once the reader's history was drained empty: every hole below the
// highest sequence number received is then a gap.
#include <cstdint>
#include <map>
#include <optional>
#include <string_view>
#include <vector>

namespace cstr::historian {

enum class GapKind {
  Loss,      // missing between two samples received in the same run: the historian lost them
  Outage,    // missing across a historian restart: published while it was down (or received and
             // not committed before a kill), and not redelivered by durability; or left out
             // while the disk refused writes and the memory bound was reached
  Join,      // before the first sample ever received from a writer: published before the
             // historian matched it (volatile topics) or beyond durability's depth
  NotOwner,  // command topic only: another writer owned the instance meanwhile (exclusive
             // ownership filters the weaker writers' samples out; not a loss)
};
[[nodiscard]] std::string_view toString(GapKind k) noexcept;

struct SequenceGap {
  uint64_t first_missing = 0;
  uint64_t last_missing = 0;
  GapKind kind = GapKind::Loss;
  [[nodiscard]] uint64_t count() const noexcept { return last_missing - first_missing + 1; }
};

class SequenceState {
 public:
  SequenceState() = default;  // never seen
  /// State left by an earlier run: everything up to `frontier` was accounted for.
  static SequenceState restored(uint64_t frontier);

  /// false if `seq` was already received (durability redelivers after a restart): skip it.
  /// `owner_tag` (command topic): how many times the instance's owner had changed when the
  /// sample arrived; a hole between samples with different tags is NotOwner, not Loss.
  /// `this_run` false: a row the previous run stored but had not settled (re-read at restart).
  bool receive(uint64_t seq, uint64_t owner_tag = 0, bool this_run = true);
  /// A sample was left out on purpose (the disk refused it and the hold bound was reached): the
  /// hole before the next sample received is an outage, not a loss.
  void markOutage() noexcept { outage_ = true; }

  /// Call when the reader is empty: returns the holes below the highest sequence number
  /// received, in order, and advances the frontier to it.
  std::vector<SequenceGap> settle();

  /// Highest sequence number such that everything up to it is received or reported missing.
  [[nodiscard]] std::optional<uint64_t> frontier() const {
    return known_ ? std::optional<uint64_t>(frontier_) : std::nullopt;
  }
  [[nodiscard]] bool pending() const noexcept { return !pending_.empty(); }

 private:
  struct Received {
    uint64_t owner_tag = 0;
    bool this_run = true;
    bool after_outage = false;
  };
  uint64_t frontier_ = 0;
  Received at_frontier_{0, false};
  bool known_ = false;
  bool outage_ = false;
  std::map<uint64_t, Received> pending_;  // received since the last settle
};

}  // namespace cstr::historian
