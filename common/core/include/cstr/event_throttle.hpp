#pragma once
// At most one event per code and interval, each carrying how many occurrences it stands for. A
// misbehaving writer can send a command every sample; the audit trail needs its count, not 100
// copies a second of the same line.
#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>

namespace cstr {

class EventThrottle {
 public:
  using Clock = std::chrono::steady_clock;
  explicit EventThrottle(Clock::duration interval = std::chrono::seconds(1)) : interval_(interval) {}

  /// Counts one occurrence of `code` at `now`. When an event is due (the first occurrence, or
  /// `interval` after the last report) returns the occurrences it reports, this one included,
  /// and starts counting afresh; otherwise nothing.
  std::optional<uint64_t> occur(const std::string& code, Clock::time_point now) {
    auto [it, first] = codes_.try_emplace(code);
    Window& w = it->second;
    ++w.count;
    if (!first && now - w.last_report < interval_) return std::nullopt;
    w.last_report = now;
    return std::exchange(w.count, 0);
  }

 private:
  struct Window {
    Clock::time_point last_report{};
    uint64_t count = 0;
  };
  Clock::duration interval_;
  std::map<std::string, Window> codes_;
};

}  // namespace cstr
