#pragma once
// The review view of cstr-hmi: one loop's measurements read from a historian database over a
// chosen window (GET /api/v1/loops/{id}/history), in the JSON shape of /trend. It reads through
// the historian's own code (cstr_historian: readRows, parseInstant); no SQL here.
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <variant>

#include "api.hpp"
#include "trend.hpp"

namespace cstr::hmi {

inline constexpr std::size_t kMaxHistoryPoints = 4000;  // a screen is a few thousand pixels wide

/// Thins a stream of samples evenly in bounded memory: keeps every stride-th sample and, when
/// 2*max are held, drops every other one and doubles the stride. The newest sample is kept too.
class EvenDecimator {
 public:
  explicit EvenDecimator(std::size_t max);
  void add(const TrendPoint& p);
  /// The samples kept, oldest first (at most 2*max + 1).
  [[nodiscard]] std::deque<TrendPoint> points() const;
  [[nodiscard]] uint64_t seen() const noexcept { return seen_; }
  [[nodiscard]] uint64_t stride() const noexcept { return stride_; }

 private:
  std::size_t max_;
  uint64_t stride_ = 1;
  uint64_t seen_ = 0;
  std::deque<TrendPoint> kept_;
  std::optional<TrendPoint> newest_;
};

/// `from=T0&to=T1` of /history, URL-decoded; either may be absent (that end open). A 400 for an
/// unknown parameter.
struct HistoryQuery {
  std::string from, to;
};
[[nodiscard]] std::variant<HistoryQuery, Answer> parseHistoryQuery(const std::string& query);

class History {
 public:
  /// Opens `path` read-only once to check it is an intact historian file (throws
  /// cstr::ParameterError naming --historian-db and what is wrong).
  explicit History(std::string path);
  /// The loop's measurements in the window as /trend's columns plus "from", "to" (ISO UTC),
  /// "samples" (rows in the window), "points" and "stride"; or a 400 naming from/to and the forms
  /// allowed.
  [[nodiscard]] std::variant<nlohmann::json, Answer> read(const std::string& loop, const HistoryQuery& q,
                                                          std::size_t max = kMaxHistoryPoints) const;
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
};

}  // namespace cstr::hmi
