#pragma once
// cstrctl watch's picture of one loop: a trend of the newest samples and a text frame drawn from
// it and the supervisor's status. No DDS and no terminal here, so the frame is a plain string.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <string>

namespace cstr::cli {

struct TrendPoint {
  double wall_s;  // seconds on the watcher's steady clock
  double c_b;
  double setpoint;  // in force: what the loop holds (cstr/peak_guard.hpp)
  double d;
  double c_af;
  uint64_t seq;       // the plant's sample number
  double model_time;  // [min]
  double requested;   // the setpoint asked for; above `setpoint` when it is unreachable
};

/// The samples of the last `window_s` seconds, thinned to at most `max_points` (the plant sends
/// 100 a second; a terminal shows about 160 columns of braille dots).
class Trend {
 public:
  Trend(double window_s, std::size_t max_points);
  void add(const TrendPoint& p);
  [[nodiscard]] const std::deque<TrendPoint>& points() const noexcept { return points_; }
  [[nodiscard]] double window() const noexcept { return window_s_; }

 private:
  double window_s_;
  double min_spacing_s_;
  std::deque<TrendPoint> points_;
};

struct FrameInput {
  std::string loop;
  int domain = 0;
  const Trend* trend = nullptr;
  std::string applied;         // the controller whose command the newest sample applied
  nlohmann::json status;       // the body of the newest status reply; null if none yet
  std::string status_problem;  // why there is no fresh status ("" when it is fresh)
  double now_s = 0.0;          // same clock as TrendPoint::wall_s
  int width = 80;
  int height = 24;
  bool color = false;
};

/// The whole screen, one line per row, without cursor movement.
std::string renderFrame(const FrameInput& in);

/// A chart of two series in braille cells (2 x 4 dots a cell), `rows` lines of `cols` cells;
/// y from lo (bottom) to hi (top), x from now - window (left) to now (right).
std::string brailleChart(const std::deque<TrendPoint>& pts, double (*y1)(const TrendPoint&),
                         double (*y2)(const TrendPoint&), double lo, double hi, double now_s, double window_s, int cols,
                         int rows);

}  // namespace cstr::cli
