#pragma once
// PNG plots through gnuplot (Debian's gnuplot-nox): we write the data and a script, gnuplot
// renders. Writing a rasteriser ourselves would be worse in every way.
#include <string>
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
  std::string yrange;  // e.g. "[-0.5:2]"; empty = auto
};

struct Figure {
  std::string title;
  std::string xlabel;
  std::vector<Panel> panels;  // stacked vertically, shared x axis
  int width = 1000;
  int height = 700;
};

/// Renders fig to png_path. Throws std::runtime_error if gnuplot fails or is missing; the data
/// and script stay next to the PNG (png_path + ".dat", ".gp") so the plot can be redone by hand.
void renderPng(const Figure& fig, const std::string& png_path);

}  // namespace cstr::tooling
