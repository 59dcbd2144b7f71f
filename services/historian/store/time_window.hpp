#pragma once
// Time windows for replay, export, audit and the HMI's history: ISO-8601 UTC instants or
// offsets from the first (+S) or last (-S) recorded measurement, in seconds. No DDS.
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace cstr::historian {

struct TimeWindow {
  int64_t from_ns = std::numeric_limits<int64_t>::min();
  int64_t to_ns = std::numeric_limits<int64_t>::max();
  [[nodiscard]] bool contains(int64_t t) const noexcept { return t >= from_ns && t <= to_ns; }
};

/// The first and last recorded measurement's source time: what +S and -S count from. Only a
/// measurement is certainly recorded time: its topic is volatile, so the historian never receives
/// one written before it joined, whereas the durable topics (setpoint, swaps, events) hand it
/// their history on joining, perhaps hours older than the recording.
struct RecordedSpan {
  int64_t first_ns = 0, last_ns = 0;
  uint64_t measurements = 0;  // 0: no measurement recorded; an offset then has nothing to count from
  [[nodiscard]] bool empty() const noexcept { return measurements == 0; }
};

/// Over every file, every loop. The one definition of the record's span: export, replay, audit
/// and the HMI all resolve +S/-S through it.
RecordedSpan recordedSpan(const std::vector<std::string>& files);

/// "2025-03-01T12:00:00.250Z" (UTC, 'Z' optional), "+12.5" (after the span's first measurement),
/// "-30" (before its last). Throws ParameterError naming the text and the forms allowed, or, for
/// an offset, that no measurement was recorded.
int64_t parseInstant(std::string_view text, const RecordedSpan& span);

/// Empty texts leave that end open.
TimeWindow resolveWindow(const std::string& from, const std::string& to, const std::vector<std::string>& files);

/// "2025-03-01T12:00:00.250Z".
std::string isoUtc(int64_t ns);

}  // namespace cstr::historian
