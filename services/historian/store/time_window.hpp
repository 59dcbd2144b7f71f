#pragma once
// Time windows for replay, export and audit: ISO-8601 UTC instants or offsets from the first
// (+S) or last (-S) recorded sample, in seconds. No DDS.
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

/// "2025-03-01T12:00:00.250Z" (UTC, 'Z' optional), "+12.5" (after first_ns), "-30" (before
/// last_ns). Throws ParameterError naming the text and the forms allowed.
int64_t parseInstant(std::string_view text, int64_t first_ns, int64_t last_ns);

/// Empty texts leave that end open.
TimeWindow resolveWindow(const std::string& from, const std::string& to, const std::vector<std::string>& files);

/// Earliest and latest DDS source timestamp over every sample table of the files ({0, 0} if none).
std::pair<int64_t, int64_t> sourceTimeRange(const std::vector<std::string>& files);

/// "2025-03-01T12:00:00.250Z".
std::string isoUtc(int64_t ns);

}  // namespace cstr::historian
