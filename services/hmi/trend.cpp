#include "trend.hpp"

#include "cstr/peak_guard.hpp"

#include <algorithm>
#include <iterator>

namespace cstr::hmi {

void Trend::add(const TrendPoint& p) {
  if (!points_.empty() && p.seq <= points_.back().seq) {
    points_.clear();
    ++generation_;
  }
  points_.push_back(p);
  while (points_.size() > max_ || (points_.size() > 1 && points_.back().wall_ns - points_.front().wall_ns > span_ns_))
    points_.pop_front();
}

nlohmann::json Trend::columns(std::deque<TrendPoint>::const_iterator from, std::deque<TrendPoint>::const_iterator to,
                              std::size_t stride) {
  nlohmann::json t = nlohmann::json::array(), seq = nlohmann::json::array(), mt = nlohmann::json::array(),
                 cb = nlohmann::json::array(), sp = nlohmann::json::array(), u = nlohmann::json::array(),
                 caf = nlohmann::json::array(), ca = nlohmann::json::array(), mode = nlohmann::json::array(),
                 applied = nlohmann::json::array(), in_force = nlohmann::json::array();
  // The setpoint the loop holds, by the controllers' own rule (one guard per call: its cache is
  // not shared between the server's threads).
  const PeakGuard guard{PeakGuardRules{}};
  std::size_t i = 0;
  for (auto it = from; it != to; ++it, ++i) {
    const bool edge = it != from && std::prev(it)->mode != it->mode;
    if (i % stride != 0 && std::next(it) != to && !edge) continue;
    t.push_back(static_cast<double>(it->wall_ns) / 1e9);
    seq.push_back(it->seq);
    mt.push_back(it->model_time);
    cb.push_back(it->c_b);
    sp.push_back(it->setpoint);
    in_force.push_back(guard.assess(it->c_af, it->setpoint, it->u, 0.0).setpoint);
    u.push_back(it->u);
    caf.push_back(it->c_af);
    ca.push_back(it->c_a);
    mode.push_back(it->mode == 1 ? "failsafe" : it->mode == 2 ? "starting" : "normal");
    applied.push_back(it->applied);
  }
  return {{"t", t},
          {"seq", seq},
          {"model_time", mt},
          {"c_b", cb},
          {"setpoint", sp},
          {"d", u},
          {"c_af", caf},
          {"c_a", ca},
          {"mode", mode},
          {"applied", applied},
          {"setpoint_in_force", in_force}};
}

nlohmann::json Trend::window(double seconds, std::size_t max) const {
  if (points_.empty()) return columns(points_.end(), points_.end());
  const int64_t from_ns = points_.back().wall_ns - static_cast<int64_t>(seconds * 1e9);
  const auto from = std::lower_bound(points_.begin(), points_.end(), from_ns,
                                     [](const TrendPoint& p, int64_t t) { return p.wall_ns < t; });
  const auto n = static_cast<std::size_t>(points_.end() - from);
  return columns(from, points_.end(), max == 0 || n <= max ? 1 : (n + max - 1) / max);
}

nlohmann::json Trend::thinned(const std::deque<TrendPoint>& points, std::size_t max) {
  const auto n = points.size();
  return columns(points.begin(), points.end(), max == 0 || n <= max ? 1 : (n + max - 1) / max);
}

nlohmann::json Trend::after(uint64_t after, uint64_t* last, std::size_t max) const {
  auto from = std::upper_bound(points_.begin(), points_.end(), after,
                               [](uint64_t s, const TrendPoint& p) { return s < p.seq; });
  if (static_cast<std::size_t>(points_.end() - from) > max) from = points_.end() - static_cast<std::ptrdiff_t>(max);
  if (last != nullptr) *last = points_.empty() ? after : std::max(after, points_.back().seq);
  return columns(from, points_.end());
}

}  // namespace cstr::hmi
