#include "report.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <stdexcept>

#include "cstr/tooling/plot.hpp"

namespace cstr::sim {

namespace {
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string cell(double v, int prec = 3) {
  if (!std::isfinite(v)) return "n/a";
  std::ostringstream os;
  os << std::fixed << std::setprecision(prec) << v;
  return os.str();
}

const ScenarioResult* find(const std::vector<ScenarioResult>& rs, const std::string& label) {
  for (const auto& r : rs)
    if (r.controller == label) return &r;
  return nullptr;
}
}  // namespace

nlohmann::json toJson(const ScenarioResult& r) {
  const auto& m = r.metrics;
  return {{"scenario", r.scenario},
          {"controller", r.controller},
          {"rise_time", num(m.rise_time)},
          {"settling_time", num(m.settling_time)},
          {"overshoot_pct", num(m.overshoot_pct)},
          {"undershoot_pct", num(m.undershoot_pct)},
          {"peak_time", num(m.peak_time)},
          {"iae", num(m.iae)},
          {"ise", num(m.ise)},
          {"itae", num(m.itae)},
          {"u_min", num(m.u_min)},
          {"u_max", num(m.u_max)},
          {"u_total_variation", num(m.u_total_variation)},
          {"final_output", num(r.trajectory.back().y)},
          {"final_setpoint", num(r.trajectory.back().r)}};
}

void writeCsv(const ScenarioResult& r, const std::string& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << "t_min,setpoint,c_b,u,c_af,c_a\n" << std::setprecision(10);
  for (const auto& s : r.trajectory)
    f << s.t << ',' << s.r << ',' << s.y << ',' << s.u << ',' << s.caf << ',' << s.ca << '\n';
}

void printPaperTables(std::ostream& os, const std::vector<ScenarioResult>& rs) {
  struct PaperRow {
    const char* label;
    const char* ours;
    double rise, settle, over, peak, iae, ise, itae;
  };
  const PaperRow rows[] = {{"PID", "pid", 2.92, 7.42, 7.43, 1.07, 2.141, 1.465, 3.179},
                           {"HYBRID", "hybrid", 1.08, 2.0, 0.0, 0.997, 0.9549, 0.5198, 2.325}};
  os << "Table 1: Transient response (time in min; paper | ours)\n";
  os << std::left << std::setw(12) << "controller" << std::setw(20) << "rise time" << std::setw(20) << "settling time"
     << std::setw(20) << "overshoot %" << std::setw(20) << "peak time"
     << "\n";
  for (const auto& p : rows) {
    const auto* r = find(rs, p.ours);
    if (!r) continue;
    const auto& m = r->metrics;
    auto pair = [](double a, double b) { return cell(a, 3) + " | " + cell(b, 3); };
    os << std::setw(12) << p.label << std::setw(20) << pair(p.rise, m.rise_time) << std::setw(20)
       << pair(p.settle, m.settling_time) << std::setw(20) << pair(p.over, m.overshoot_pct) << std::setw(20)
       << pair(p.peak, m.peak_time) << "\n";
  }
  os << "\nTable 2: Performance criteria (paper | ours)\n";
  os << std::setw(12) << "controller" << std::setw(22) << "IAE" << std::setw(22) << "ISE" << std::setw(22) << "ITAE"
     << "\n";
  for (const auto& p : rows) {
    const auto* r = find(rs, p.ours);
    if (!r) continue;
    const auto& m = r->metrics;
    auto pair = [](double a, double b) { return cell(a, 4) + " | " + cell(b, 4); };
    os << std::setw(12) << p.label << std::setw(22) << pair(p.iae, m.iae) << std::setw(22) << pair(p.ise, m.ise)
       << std::setw(22) << pair(p.itae, m.itae) << "\n";
  }
  os << std::right << "\n";
}

void printMetricsTable(std::ostream& os, const std::vector<ScenarioResult>& rs) {
  if (rs.empty()) return;
  os << "Scenario " << rs.front().scenario << "\n";
  os << std::left << std::setw(16) << "controller" << std::right;
  for (const char* h : {"rise", "settle", "over%", "under%", "peak_t", "IAE", "ISE", "ITAE", "u_min", "u_max", "u_TV"})
    os << std::setw(9) << h;
  os << "\n";
  for (const auto& r : rs) {
    const auto& m = r.metrics;
    os << std::left << std::setw(16) << r.controller << std::right;
    for (double v : {m.rise_time, m.settling_time, m.overshoot_pct, m.undershoot_pct, m.peak_time, m.iae, m.ise, m.itae,
                     m.u_min, m.u_max, m.u_total_variation})
      os << std::setw(9) << cell(v, 3);
    os << "\n";
  }
  os << "\n";
}

void plotScenario(const std::vector<ScenarioResult>& rs, const std::string& png, bool deviation) {
  using tooling::Series;
  tooling::Figure fig;
  fig.title = "Scenario " + rs.front().scenario + (deviation ? " (deviation variables)" : "");
  fig.xlabel = "time [min]";
  tooling::Panel out{deviation ? "C_B - C_Bs [mol/L]" : "C_B [mol/L]", {}, ""};
  tooling::Panel in{deviation ? "D - D_s [1/min]" : "D [1/min]", {}, ""};
  Series sp{"setpoint", {}, {}, "lines dt 2 lc 'black'"};
  for (const auto& s : rs.front().trajectory) {
    sp.x.push_back(s.t);
    sp.y.push_back(s.r);
  }
  out.series.push_back(sp);
  int color = 1;
  for (const auto& r : rs) {
    // The same colour for a controller in both panels.
    const std::string lc = " lw 1.5 lc " + std::to_string(color++);
    Series y{r.controller, {}, {}, "lines" + lc};
    Series u{r.controller, {}, {}, "steps" + lc};
    for (const auto& s : r.trajectory) {
      y.x.push_back(s.t);
      y.y.push_back(s.y);
      u.x.push_back(s.t);
      u.y.push_back(s.u);
    }
    out.series.push_back(std::move(y));
    in.series.push_back(std::move(u));
  }
  // The derivative kick of an unfiltered PID reaches tens of 1/min in one sample; clip the view so
  // the rest of the input stays readable (the full range is in the CSV and the u_max column).
  if (deviation) in.yrange = "[-3:6]";
  fig.panels = {out, in};
  tooling::renderPng(fig, png);
}

}  // namespace cstr::sim
