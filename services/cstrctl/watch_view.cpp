#include "watch_view.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "output.hpp"

namespace cstr::cli {

using json = nlohmann::json;

Trend::Trend(double window_s, std::size_t max_points)
    : window_s_(window_s), min_spacing_s_(window_s / static_cast<double>(std::max<std::size_t>(max_points, 2))) {}

void Trend::add(const TrendPoint& p) {
  // Keep the newest sample of every spacing interval: the chart stays exact at its resolution.
  if (points_.size() >= 2 && p.wall_s - points_[points_.size() - 2].wall_s < min_spacing_s_) points_.back() = p;
  else points_.push_back(p);
  while (!points_.empty() && points_.front().wall_s < p.wall_s - window_s_) points_.pop_front();
}

namespace {

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

/// UTF-8 of a braille cell with the given dot bits (U+2800 + bits).
void appendBraille(std::string& out, unsigned bits) {
  const unsigned cp = 0x2800 + bits;
  out += static_cast<char>(0xE0 | (cp >> 12));
  out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
  out += static_cast<char>(0x80 | (cp & 0x3F));
}

/// Pads (or cuts) a line to `width` columns; braille cells count as one column each.
std::string fit(std::string s, int width) {
  int cols = 0;
  std::size_t cut = s.size();
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if ((c & 0xC0) == 0x80) continue;  // continuation byte
    if (cols == width) {
      cut = i;
      break;
    }
    ++cols;
  }
  s.resize(cut);
  if (cols < width) s.append(static_cast<std::size_t>(width - cols), ' ');
  return s;
}

struct Range {
  double lo, hi;
};

Range rangeOf(const std::deque<TrendPoint>& pts, double (*a)(const TrendPoint&), double (*b)(const TrendPoint&),
              double min_span) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& p : pts)
    for (const auto f : {a, b})
      if (f != nullptr && std::isfinite(f(p))) {
        lo = std::min(lo, f(p));
        hi = std::max(hi, f(p));
      }
  if (!std::isfinite(lo)) return {0.0, 1.0};
  const double mid = 0.5 * (lo + hi);
  const double span = std::max(hi - lo, min_span) * 1.15;  // a margin, so no trace lies on the border
  return {mid - span / 2, mid + span / 2};
}

double cb(const TrendPoint& p) { return p.c_b; }
double sp(const TrendPoint& p) { return p.setpoint; }
double dil(const TrendPoint& p) { return p.d; }

}  // namespace

std::string brailleChart(const std::deque<TrendPoint>& pts, double (*y1)(const TrendPoint&),
                         double (*y2)(const TrendPoint&), double lo, double hi, double now_s, double window_s, int cols,
                         int rows) {
  const int dots_x = cols * 2, dots_y = rows * 4;
  std::vector<unsigned> cells(static_cast<std::size_t>(cols * rows), 0);
  static constexpr unsigned kBit[2][4] = {{0x01, 0x02, 0x04, 0x40}, {0x08, 0x10, 0x20, 0x80}};
  auto plot = [&](double t, double y) {
    if (!std::isfinite(y) || hi <= lo) return;
    const int x = static_cast<int>(std::floor((t - (now_s - window_s)) / window_s * dots_x));
    const int v = static_cast<int>(std::floor((hi - y) / (hi - lo) * dots_y));
    if (x < 0 || x >= dots_x || v < 0 || v >= dots_y) return;
    cells[static_cast<std::size_t>((v / 4) * cols + x / 2)] |= kBit[x % 2][v % 4];
  };
  for (const auto& p : pts) {
    plot(p.wall_s, y1(p));
    if (y2 != nullptr) plot(p.wall_s, y2(p));
  }
  std::string out;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) appendBraille(out, cells[static_cast<std::size_t>(r * cols + c)]);
    out += '\n';
  }
  return out;
}

std::string renderFrame(const FrameInput& in) {
  const int width = std::max(in.width, 40);
  std::vector<std::string> lines;
  const char* bold = in.color ? "\x1b[1m" : "";
  const char* red = in.color ? "\x1b[1;31m" : "";
  const char* off = in.color ? "\x1b[0m" : "";
  lines.push_back(std::string(bold) + "cstrctl watch: loop " + in.loop + ", domain " + std::to_string(in.domain) + off +
                  "   (Ctrl-C quits)");

  const TrendPoint* last = in.trend != nullptr && !in.trend->points().empty() ? &in.trend->points().back() : nullptr;
  const json& plant = at(in.status, "plant");
  // Sample and time from the newest measurement (every frame); the mode from the status.
  const std::string mode = str(at(plant, "mode"));
  lines.push_back("plant      " + std::string(mode == "normal" || mode == "-" ? "" : red) + mode + off +
                  (last != nullptr
                       ? " at sample " + std::to_string(last->seq) + ", t = " + fmt("%.2f", last->model_time) + " min"
                       : ""));
  if (last != nullptr) {
    lines.push_back("C_B        " + fmt("%.4f", last->c_b) + " mol/L   setpoint " + fmt("%.4f", last->setpoint) +
                    "   error " + fmt("%+.4f", last->setpoint - last->c_b) +
                    (last->requested > last->setpoint ? std::string("   ") + red + "requested " +
                                                            fmt("%.4f", last->requested) + " is unreachable" + off
                                                      : std::string()));
    lines.push_back("D          " + fmt("%.4f", last->d) + " 1/min from '" + in.applied + "'   C_Af " +
                    fmt("%.3f", last->c_af) + " mol/L");
  } else {
    lines.push_back("C_B        no measurement yet");
    lines.push_back("D          -");
  }
  const json& active = at(in.status, "active");
  std::string ctl = "in charge  " + str(at(active, "id")) + " (epoch " + str(at(active, "epoch")) + ")";
  if (at(in.status, "controllers").is_array()) {
    ctl += "   standbys:";
    bool any = false;
    for (const auto& c : at(in.status, "controllers")) {
      if (at(c, "id") == at(active, "id")) continue;
      const bool alive = at(c, "alive") == true;
      ctl += std::string(any ? "; " : " ") + str(at(c, "id")) + " " + (alive ? "" : red) + str(at(c, "role")) +
             (alive ? ", alive" : ", NOT alive") + off;
      any = true;
    }
    if (!any) ctl += std::string(" ") + red + "none" + off;
  }
  lines.push_back(ctl);
  std::string alarms = "alarms     ";
  if (!at(in.status, "alarms").is_array() || at(in.status, "alarms").empty()) {
    alarms += "none active";
  } else {
    alarms += red;
    for (const auto& a : at(in.status, "alarms")) alarms += str(at(a, "code")) + " ";
    alarms += off;
  }
  if (at(in.status, "unacknowledged").is_number() && at(in.status, "unacknowledged").get<int64_t>() > 0)
    alarms += "  (" + str(at(in.status, "unacknowledged")) + " unacknowledged)";
  lines.push_back(alarms);
  lines.push_back(in.status_problem.empty() ? "" : std::string(red) + "supervisor " + in.status_problem + off);

  // The charts share what rows are left: two thirds to C_B, a third to D.
  const int label_w = 9;
  const int cols = std::max(10, width - label_w - 1);
  const int free_rows = std::max(6, in.height - static_cast<int>(lines.size()) - 3);
  const int cb_rows = std::max(3, free_rows * 2 / 3);
  const int d_rows = std::max(2, free_rows - cb_rows);
  const double window = in.trend != nullptr ? in.trend->window() : 60.0;
  static const std::deque<TrendPoint> none;
  const auto& pts = in.trend != nullptr ? in.trend->points() : none;
  auto chart = [&](const std::string& title, double (*a)(const TrendPoint&), double (*b)(const TrendPoint&),
                   double min_span, int rows, const char* unit_fmt) {
    const Range r = rangeOf(pts, a, b, min_span);
    lines.push_back(title + " over the last " + fmt("%.0f", window) + " s");
    const std::string body = brailleChart(pts, a, b, r.lo, r.hi, in.now_s, window, cols, rows);
    std::size_t from = 0;
    for (int row = 0; row < rows; ++row) {
      const std::size_t nl = body.find('\n', from);
      std::string label(label_w, ' ');
      if (row == 0) label = fit(fmt(unit_fmt, r.hi), label_w);
      if (row == rows - 1) label = fit(fmt(unit_fmt, r.lo), label_w);
      lines.push_back(label + "|" + body.substr(from, nl - from));
      from = nl + 1;
    }
  };
  chart("C_B and its setpoint [mol/L]", cb, sp, 0.01, cb_rows, "%.4f");
  chart("D [1/min]", dil, nullptr, 0.05, d_rows, "%.3f");

  std::string out;
  for (auto& l : lines) {
    // Colour codes take no columns: fit only uncoloured lines, never cut an escape sequence.
    out += (in.color && l.find('\x1b') != std::string::npos) ? l : fit(l, width);
    out += '\n';
  }
  return out;
}

}  // namespace cstr::cli
