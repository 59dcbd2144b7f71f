#pragma once
// Loop round trips measured by the plant (docs/performance.md, "Loop latency"): from the moment
// sample k is handed to the measurement writer to the moment the first command answering k is
// taken from the command reader, on the plant's steady clock. Answers that arrive after the next
// sample went out still count (the stamps of the last kSlots samples are kept), so the tail is
// not cut at one period. Everything is sized at start-up: recording never allocates on the
// loop thread; past the recorder's capacity, round trips are only counted.
#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace cstr::plant {

/// Send stamps of one loop's newest samples.
class RoundTripClock {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr size_t kSlots = 32;
  void sent(uint64_t seq, Clock::time_point at) noexcept { slots_[seq % kSlots] = {seq, at, false}; }
  /// The round trip of sample seq if this is its first answer and its stamp is still kept.
  bool answered(uint64_t seq, Clock::time_point at, Clock::duration& rtt) noexcept {
    Slot& s = slots_[seq % kSlots];
    if (s.seq != seq || s.answered) return false;
    s.answered = true;
    rtt = at - s.at;
    return true;
  }

 private:
  struct Slot {
    uint64_t seq = UINT64_MAX;
    Clock::time_point at{};
    bool answered = true;
  };
  std::array<Slot, kSlots> slots_{};
};

class LatencyRecorder {
 public:
  explicit LatencyRecorder(size_t capacity) { rtt_ns_.reserve(capacity); }

  void record(std::chrono::steady_clock::duration rtt) noexcept {
    if (rtt_ns_.size() == rtt_ns_.capacity()) {
      dropped_ += rtt_ns_.capacity() > 0;  // capacity 0: not recording at all
      return;
    }
    rtt_ns_.push_back(std::chrono::duration_cast<std::chrono::nanoseconds>(rtt).count());
  }
  [[nodiscard]] size_t size() const noexcept { return rtt_ns_.size(); }
  [[nodiscard]] uint64_t dropped() const noexcept { return dropped_; }

  /// One round trip per line in microseconds, in arrival order. Throws if the file cannot be written.
  void write(const std::string& path) const;

 private:
  std::vector<int64_t> rtt_ns_;
  uint64_t dropped_ = 0;
};

}  // namespace cstr::plant
