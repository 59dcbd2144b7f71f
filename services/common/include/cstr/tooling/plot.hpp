#pragma once
// PNG plots through gnuplot (Debian's gnuplot-nox): we write the data and a script, gnuplot
// renders. Writing a rasteriser ourselves would be worse in every way.
#include <string>
#include <utility>
#include <vector>

namespace cstr::tooling {

struct Series {
  std::string title;
  std::vector<double> x;
  std::vector<double> y;
  std::string style = "lines";  // gnuplot "with" clause
};

struct Panel {
  std::string ylabel;
  std::vector<Series> series;
  std::string yrange;  // e.g. "[-0.5:2]"; empty = auto, with 5 % headroom so no trace lies on a border
};

/// A vertical line through every panel at x (an event: a setpoint step, a swap, ...). Markers
/// of the same kind share a colour and one legend entry; label (optional) is written beside the
/// line at the top of the first panel.
struct Marker {
  double x = 0.0;
  std::string kind;
  std::string color;  // gnuplot colour name or '#rrggbb'
  std::string label;
};

/// A shaded stretch [x0, x1] through every panel (a period: fail-safe, ...).
struct Span {
  double x0 = 0.0;
  double x1 = 0.0;
  std::string kind;
  std::string color;
};

struct Figure {
  std::string title;
  std::string subtitle;  // second title line, e.g. the wall-clock span
  std::string xlabel;
  std::vector<Panel> panels;  // stacked vertically, shared x axis
  std::vector<Marker> markers;
  std::vector<Span> spans;
  // Tics on a second x axis above the first panel: (x in the x axis' units, label), e.g. the
  // UTC wall clock of a model time.
  std::vector<std::pair<double, std::string>> x2tics;
  std::string x2label;
  int width = 1000;
  int height = 700;
};

/// Renders fig to png_path. Throws std::runtime_error naming gnuplot's message if gnuplot fails
/// or is missing. The script (data inline) is written to a private temporary directory that is
/// removed afterwards: nothing but the PNG is left behind.
void renderPng(const Figure& fig, const std::string& png_path);

/// The gnuplot script renderPng runs (data inline as datablocks); for tests and by-hand redraws.
std::string gnuplotScript(const Figure& fig, const std::string& png_path);

}  // namespace cstr::tooling
