#include "cstr/tooling/plot.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

namespace cstr::tooling {

namespace fs = std::filesystem;

namespace {

// A gnuplot single-quoted string: only ' is special, written twice.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

// A gnuplot double-quoted string (the only kind in which "\n" is a line break).
std::string dquoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

// mkdtemp owner: the directory and everything in it go when it does, on every path out.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "cstr-plot-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr)
      throw std::runtime_error("cannot create a temporary directory for gnuplot: " + std::string(std::strerror(errno)));
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

}  // namespace

std::string gnuplotScript(const Figure& fig, const std::string& png_path) {
  std::ostringstream g;
  g << std::setprecision(12);
  // Data inline, one datablock per series: the script is all gnuplot needs.
  int index = 0;
  for (const auto& p : fig.panels)
    for (const auto& s : p.series) {
      g << "$d" << index++ << " << EOD\n";
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) g << s.x[i] << ' ' << s.y[i] << '\n';
      g << "EOD\n";
    }
  const bool x2 = !fig.x2tics.empty();
  const int title_lines = (fig.title.empty() ? 0 : 1) + (fig.subtitle.empty() ? 0 : 1);
  // Fixed screen margins for every panel: the plot areas line up whatever the width of the tic
  // labels or of the key of each panel (gnuplot's automatic margins differ panel by panel).
  const double left = 0.09, right = 0.80, bottom = 0.08;
  const double top = 1.0 - 0.035 * title_lines - (x2 ? 0.06 : 0.01);
  g << "set terminal pngcairo noenhanced size " << fig.width << "," << fig.height << " font 'sans,10'\n"
    << "set output " << quoted(png_path) << "\n"
    << "set grid\nset key outside right top\n"
    // Autoscaled y ranges get 5 % headroom exactly (no extension to the next tic): a trace at the
    // extreme of its range, such as a constant setpoint, is never drawn on the border.
    << "set autoscale yfix\nset offsets 0, 0, graph 0.05, graph 0.05\n";
  // One x range for every panel, the data's own (no extension to the next tic).
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  for (const auto& p : fig.panels)
    for (const auto& s : p.series)
      for (double x : s.x)
        if (std::isfinite(x)) {
          xmin = std::min(xmin, x);
          xmax = std::max(xmax, x);
        }
  if (xmax > xmin) g << "set xrange [" << xmin << ":" << xmax << "]\n";
  for (const auto& s : fig.spans)
    g << "set object rect from first " << s.x0 << ", graph 0 to first " << s.x1 << ", graph 1 fc rgb "
      << quoted(s.color) << " fs transparent solid 0.25 noborder behind\n";
  for (const auto& m : fig.markers)
    g << "set arrow from first " << m.x << ", graph 0 to first " << m.x << ", graph 1 nohead lw 1.2 dt 2 lc rgb "
      << quoted(m.color) << " front\n";
  std::string title = fig.title + (fig.subtitle.empty() ? "" : "\n" + fig.subtitle);
  g << "set multiplot layout " << fig.panels.size() << ",1 margins " << left << "," << right << "," << bottom << ","
    << top << " spacing 0,0.025" << (title.empty() ? "" : " title " + dquoted(title)) << "\n";
  index = 0;
  for (std::size_t i = 0; i < fig.panels.size(); ++i) {
    const auto& p = fig.panels[i];
    const bool first = i == 0;
    const bool last = i + 1 == fig.panels.size();
    g << "set ylabel " << quoted(p.ylabel) << "\n";
    g << (p.yrange.empty() ? "set autoscale yfix\n" : "set yrange " + p.yrange + "\n");
    g << (last ? "set format x '%g'\nset xlabel " + quoted(fig.xlabel) + "\n" : "set format x ''\nunset xlabel\n");
    if (first && x2) {
      g << "set link x2\nset x2tics (";
      for (std::size_t k = 0; k < fig.x2tics.size(); ++k)
        g << (k ? ", " : "") << quoted(fig.x2tics[k].second) << " " << fig.x2tics[k].first;
      g << ")\nset x2label " << quoted(fig.x2label) << "\n";
    }
    if (first)
      for (const auto& m : fig.markers)
        if (!m.label.empty())
          g << "set label " << quoted(m.label) << " at first " << m.x << ", graph 0.97 rotate by 90 right offset 0.6,0 "
            << "font ',7' tc rgb " << quoted(m.color) << " front\n";
    g << "plot ";
    for (std::size_t j = 0; j < p.series.size(); ++j)
      g << (j ? ", " : "") << "$d" << index++ << " using 1:2 with " << p.series[j].style << " title "
        << quoted(p.series[j].title);
    if (first) {
      // One legend entry per kind of marker and span (NaN plots nothing but the key sample).
      std::set<std::string> seen;
      for (const auto& s : fig.spans)
        if (seen.insert(s.kind).second)
          g << ", NaN with boxes fs transparent solid 0.25 noborder lc rgb " << quoted(s.color) << " title "
            << quoted(s.kind);
      for (const auto& m : fig.markers)
        if (seen.insert(m.kind).second)
          g << ", NaN with lines lw 1.2 dt 2 lc rgb " << quoted(m.color) << " title " << quoted(m.kind);
    }
    g << "\n";
    if (first) g << "unset label\nunset x2tics\nunset x2label\n";
  }
  g << "unset multiplot\n";
  return g.str();
}

void renderPng(const Figure& fig, const std::string& png_path) {
  const TempDir tmp;
  const fs::path gp = tmp.path() / "plot.gp";
  const fs::path log = tmp.path() / "gnuplot.log";
  {
    std::ofstream g(gp);
    g << gnuplotScript(fig, png_path);
    if (!g.flush()) throw std::runtime_error("cannot write the gnuplot script " + gp.string());
  }
  // The temporary paths are ours (no quote in them); png_path is quoted inside the script.
  const std::string cmd = "gnuplot '" + gp.string() + "' > '" + log.string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    std::ifstream l(log);
    std::stringstream msg;
    msg << l.rdbuf();
    throw std::runtime_error("gnuplot failed drawing " + png_path + " (is gnuplot-nox installed?): " + msg.str());
  }
}

}  // namespace cstr::tooling
