#pragma once
// The newest 30 minutes of one loop's measurements, for /trend and /live. Pure; the service
// guards it with its own mutex.
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <string>

namespace cstr::hmi {

struct TrendPoint {
  uint64_t seq = 0;
  int64_t wall_ns = 0;  // the plant's publication stamp
  double model_time = 0.0;
  double c_a = 0.0, c_b = 0.0, c_af = 0.0, setpoint = 0.0, u = 0.0;
  int mode = 0;  // 0 normal, 1 fail-safe, 2 starting (the wire PlantMode)
  std::string applied;
};

class Trend {
 public:
  explicit Trend(double span_s = 1800.0, std::size_t max_points = 200000)
      : span_ns_(static_cast<int64_t>(span_s * 1e9)), max_(max_points) {}

  /// Appends a sample; a seq not above the newest (a restarted plant) starts the trend afresh.
  void add(const TrendPoint& p);
  /// Points stamped within `seconds` of the newest one, every k-th so that at most `max` are
  /// sent (30 min at 100 Hz is 180 000 samples; a screen is a few thousand pixels wide). The
  /// newest point and every fail-safe change are always kept.
  [[nodiscard]] nlohmann::json window(double seconds, std::size_t max = 4000) const;
  /// Points with seq > after, at most `max`; the newest seq sent goes to *last.
  [[nodiscard]] nlohmann::json after(uint64_t after, uint64_t* last, std::size_t max = 2000) const;
  [[nodiscard]] uint64_t newestSeq() const noexcept { return points_.empty() ? 0 : points_.back().seq; }
  /// Bumped on every restart of the trend, so a live client knows to start over.
  [[nodiscard]] uint64_t generation() const noexcept { return generation_; }
  [[nodiscard]] std::size_t size() const noexcept { return points_.size(); }
  /// All of `points` as columns, every k-th so that at most `max` (+ the newest) are sent; the
  /// historian review (history.hpp) draws through the same shape.
  [[nodiscard]] static nlohmann::json thinned(const std::deque<TrendPoint>& points, std::size_t max);

 private:
  /// Column-wise JSON ({"t": [...], "c_b": [...], ...}): what uPlot draws from, and compact.
  static nlohmann::json columns(std::deque<TrendPoint>::const_iterator from, std::deque<TrendPoint>::const_iterator to,
                                std::size_t stride = 1);
  int64_t span_ns_;
  std::size_t max_;
  std::deque<TrendPoint> points_;
  uint64_t generation_ = 0;
};

}  // namespace cstr::hmi
