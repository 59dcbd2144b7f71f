#pragma once
// `cstr-historian verify`: re-walks the hash chain in record-id order over every table and names
// each altered, deleted or inserted row. No DDS.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "store/database.hpp"

namespace cstr::historian {

struct ChainProblem {
  std::string kind;      // altered | deleted | inserted | head | link
  int64_t rid = 0;       // first rid concerned (deleted: first missing)
  int64_t last_rid = 0;  // deleted: last missing; otherwise = rid
  std::string table;     // "" when unknown (a deleted row's table is gone with it)
  std::string detail;
};

struct SegmentVerification {
  std::string path;
  uint64_t rows = 0;
  int64_t first_rid = 0;  // from meta: where this segment's chain starts
  int64_t last_rid = 0;   // chain head recorded in the file
  std::string prev_hex;   // chain value before first_rid (genesis or previous segment's head)
  std::string head_hex;   // recorded head
  std::vector<ChainProblem> problems;
  bool truncated = false;  // more problems than reported
  [[nodiscard]] bool ok() const noexcept { return problems.empty(); }
};

struct VerifyResult {
  std::vector<SegmentVerification> segments;
  std::vector<ChainProblem> links;  // between consecutive segments
  [[nodiscard]] bool ok() const;
  [[nodiscard]] const ChainProblem* firstProblem() const;
  [[nodiscard]] nlohmann::json toJson() const;
  [[nodiscard]] std::string summary() const;  // human-readable, several lines
};

SegmentVerification verifySegment(const Database& db, std::size_t max_problems = 50);
/// The chain hash stored with record `rid` (hex), searched in every table of the files.
std::optional<std::string> storedHashAt(const std::vector<std::string>& paths, int64_t rid);

/// Verifies each file (oldest first) and that each one's chain starts at the previous one's head.
VerifyResult verifyFiles(const std::vector<std::string>& paths, std::size_t max_problems = 50);

}  // namespace cstr::historian
