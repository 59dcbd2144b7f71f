#include "cstr/tooling/plot.hpp"

#include <cstdlib>
#include <fstream>
#include <stdexcept>

namespace cstr::tooling {

void renderPng(const Figure& fig, const std::string& png_path) {
  const std::string dat = png_path + ".dat";
  const std::string gp = png_path + ".gp";
  {
    std::ofstream d(dat);
    if (!d) throw std::runtime_error("cannot write " + dat);
    // One gnuplot data block per series, separated by two blank lines (addressed with `index`).
    for (const auto& p : fig.panels)
      for (const auto& s : p.series) {
        d << "# " << s.title << "\n";
        for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) d << s.x[i] << ' ' << s.y[i] << '\n';
        d << "\n\n";
      }
  }
  std::ofstream g(gp);
  if (!g) throw std::runtime_error("cannot write " + gp);
  g << "set terminal pngcairo noenhanced size " << fig.width << "," << fig.height << " font 'sans,10'\n"
    << "set output '" << png_path << "'\n"
    << "set multiplot layout " << fig.panels.size() << ",1 title '" << fig.title << "'\n"
    << "set grid\nset key outside right\n";
  int index = 0;
  for (std::size_t i = 0; i < fig.panels.size(); ++i) {
    const auto& p = fig.panels[i];
    g << "set ylabel '" << p.ylabel << "'\n";
    g << (p.yrange.empty() ? "set autoscale y\n" : "set yrange " + p.yrange + "\n");
    g << (i + 1 == fig.panels.size() ? "set xlabel '" + fig.xlabel + "'\n" : "unset xlabel\n");
    g << "plot ";
    for (std::size_t j = 0; j < p.series.size(); ++j) {
      g << (j ? ", " : "") << "'" << dat << "' index " << index++ << " using 1:2 with " << p.series[j].style
        << " title '" << p.series[j].title << "'";
    }
    g << "\n";
  }
  g << "unset multiplot\n";
  g.close();
  const std::string cmd = "gnuplot '" + gp + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("gnuplot failed on " + gp + " (is gnuplot-nox installed?)");
}

}  // namespace cstr::tooling
