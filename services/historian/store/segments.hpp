#pragma once
// Rotated segments of one database: the active file keeps the name given with --db; a sealed
// segment is renamed <stem>.<NNNNNN>.db beside it (NNNNNN = its segment index). The hash chain
// runs on from one segment into the next (docs/historian.md, "Rotation and retention").
#include <chrono>
#include <string>
#include <vector>

namespace cstr::historian {

/// Path a sealed segment with `index` of the active file `active` is renamed to.
[[nodiscard]] std::string segmentPath(const std::string& active, int64_t index);

/// The sealed segments of `active`, oldest first (not including `active` itself).
[[nodiscard]] std::vector<std::string> sealedSegments(const std::string& active);

/// Sealed segments then the active file (if it exists): everything a reader should walk.
[[nodiscard]] std::vector<std::string> allSegments(const std::string& active);

struct RetentionPolicy {
  int keep_segments = 0;  // sealed segments kept; 0 = all
  double keep_days = 0;   // sealed segments younger than this (by last write) kept; 0 = all
  [[nodiscard]] bool enabled() const noexcept { return keep_segments > 0 || keep_days > 0; }
};

/// Deletes the sealed segments the policy no longer keeps (oldest first); returns their paths.
std::vector<std::string> applyRetention(const std::string& active, const RetentionPolicy& p);

}  // namespace cstr::historian
