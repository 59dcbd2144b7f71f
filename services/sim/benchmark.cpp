#include "benchmark.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <spdlog/spdlog.h>

#include "report.hpp"
#include "cstr/number_text.hpp"

namespace cstr::sim {

namespace {

struct Case {
  std::string name;
  std::string scenario;
  ScenarioOptions options;
  bool grid = false;  // over the mismatch grid, worst case reported
};

// Sum |u_k - u_(k-1)| over the last `window` minutes: a settled loop moves its input by
// nothing there, a limit cycle by its amplitude every period.
double tailVariation(const std::vector<ClosedLoopSample>& tr, double window) {
  const double t_from = tr.back().t - window;
  double tv = 0.0;
  for (std::size_t k = 1; k < tr.size(); ++k)
    if (tr[k].t > t_from) tv += std::abs(tr[k].u - tr[k - 1].u);
  return tv;
}

double cellValue(const nlohmann::json& j, const char* k) {
  return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::numeric_limits<double>::quiet_NaN();
}

/// The benchmark's cases: feed and setpoint steps, the step near the yield peak, the mismatch
/// grid's two, noise and delay.
std::vector<Case> benchmarkCases(const BenchmarkOptions& o) {
  std::vector<Case> cases;
  auto add = [&](std::string name, std::string scenario, auto tweak, bool grid = false) {
    Case c{std::move(name), std::move(scenario), o.base, grid};
    tweak(c.options);
    cases.push_back(std::move(c));
  };
  add("feed-up", "disturbance", [](ScenarioOptions&) {});
  add("feed-down", "disturbance-down", [](ScenarioOptions&) {});
  add("setpoint-up", "step-up", [](ScenarioOptions& s) { s.setpoint = 1.20; });
  add("setpoint-down", "step-down", [](ScenarioOptions& s) { s.setpoint = 1.05; });
  // 0.006 below the yield peak, where the gain dC_B/dD nears zero (issue 26: every feedback law is slow here).
  add("setpoint-near-peak", "step-up", [](ScenarioOptions& s) { s.setpoint = 1.26; });
  add(
      "mismatch-feed-up", "disturbance", [](ScenarioOptions&) {}, true);
  add(
      "mismatch-setpoint-up", "step-up", [](ScenarioOptions& s) { s.setpoint = 1.20; }, true);
  add("noise-feed-up", "disturbance", [&](ScenarioOptions& s) { s.noise_sd_cb = s.noise_sd_ca = o.noise_sd; });
  add("delay-feed-up", "disturbance", [&](ScenarioOptions& s) { s.delay_samples = o.delay_samples; });

  return cases;
}

/// Every plant with k1, k2 and k3 each scaled by 1 - m, 1 or 1 + m (27 plants).
std::vector<VanDeVusseParams> mismatchGrid(const BenchmarkOptions& o) {
  std::vector<VanDeVusseParams> grid;
  for (double f1 : {1.0 - o.mismatch, 1.0, 1.0 + o.mismatch})
    for (double f2 : {1.0 - o.mismatch, 1.0, 1.0 + o.mismatch})
      for (double f3 : {1.0 - o.mismatch, 1.0, 1.0 + o.mismatch}) {
        VanDeVusseParams p = o.base.model;
        p.k1 *= f1;
        p.k2 *= f2;
        p.k3 *= f3;
        grid.push_back(p);
      }
  return grid;
}

}  // namespace

nlohmann::json runBenchmark(const BenchmarkOptions& o, const std::vector<std::string>& labels,
                            const std::function<ControllerConfig(const std::string&, const std::string&)>& config,
                            std::ostream& table) {
  const std::vector<Case> cases = benchmarkCases(o);
  const std::vector<VanDeVusseParams> grid = mismatchGrid(o);
  // A plant that cannot hold the case's setpoints at steady state (C_B beyond the top of its
  // C_B(D) curve) is no test of a controller: none can regulate it there. Left out, and counted.
  const double cb_nominal = steadyState(o.base.model, o.base.model.d_s, o.base.model.caf_s).cb;
  auto holds = [&](const VanDeVusseParams& p, const ScenarioOptions& so) {
    const ReachableSet r = reachableSet(p, o.base.model.caf_s, 0.0, so.u_max);
    return r.contains(cb_nominal) && (so.setpoint == 0.0 || r.contains(so.setpoint));
  };
  std::ostringstream notes;

  nlohmann::json rows = nlohmann::json::array();
  std::ofstream csv(o.out_dir + "/benchmark.csv");
  if (!csv) throw std::runtime_error("cannot write " + o.out_dir + "/benchmark.csv");
  csv << "case,controller,iae,u_total_variation,settling_time,peak_deviation_pct,tail_u_variation,"
         "iae_ratio_imc_pid,tv_ratio_imc_pid,worst_plant_k1,worst_plant_k2,worst_plant_k3\n"
      << std::setprecision(10);
  table << "Benchmark (nonlinear plant; IAE [mol min/L], u_TV = sum |dD| [1/min], tail_TV over the last 5 min; "
           "ratios against imc-pid)\n";
  table << std::left << std::setw(22) << "case" << std::setw(13) << "controller" << std::right << std::setw(9) << "IAE"
        << std::setw(9) << "u_TV" << std::setw(9) << "settle" << std::setw(9) << "peak%" << std::setw(9) << "tail_TV"
        << std::setw(10) << "IAE/imc" << std::setw(9) << "TV/imc"
        << "\n";

  for (const auto& c : cases) {
    std::vector<ScenarioResult> shown;  // nominal (or worst-case) trajectories for the plot
    std::vector<nlohmann::json> case_rows;
    for (const auto& label : labels) {
      ScenarioResult worst;
      double worst_iae = -1.0;
      VanDeVusseParams worst_plant = o.base.model;
      std::vector<VanDeVusseParams> plants{o.base.model};
      if (c.grid) {
        plants.clear();
        for (const auto& p : grid)
          if (holds(p, c.options)) plants.push_back(p);
        if (&label == &labels.front())
          notes << c.name << ": " << plants.size() << " of " << grid.size() << " plants (k1, k2, k3 each x {"
                << 1.0 - o.mismatch << ", 1, " << 1.0 + o.mismatch << "}); the others cannot hold the setpoints\n";
      }
      for (const auto& plant : plants) {
        ScenarioOptions so = c.options;
        if (c.grid) so.plant_model = plant;
        const ScenarioDefinition def = makeScenario(c.scenario, so);
        ScenarioResult r = runScenario(def, so, config(label, c.scenario), label);
        // An unstable or cycling loop has a finite IAE over the window too: the worst case is the
        // largest IAE, and the tail variation below shows whether it settled.
        if (r.metrics.iae > worst_iae) {
          worst_iae = r.metrics.iae;
          worst = std::move(r);
          worst_plant = plant;
        }
      }
      worst.scenario = c.name;
      auto j = toJson(worst);
      j["case"] = c.name;
      j["tail_u_variation"] = tailVariation(worst.trajectory, 5.0);
      if (c.grid) j["worst_plant"] = {{"k1", worst_plant.k1}, {"k2", worst_plant.k2}, {"k3", worst_plant.k3}};
      writeCsv(worst, o.out_dir + "/benchmark_" + c.name + "_" + label + ".csv");
      case_rows.push_back(std::move(j));
      shown.push_back(std::move(worst));
    }
    const nlohmann::json* ref = nullptr;
    for (const auto& j : case_rows)
      if (j["controller"] == "imc-pid") ref = &j;
    for (auto& j : case_rows) {
      const double iae = cellValue(j, "iae"), tv = cellValue(j, "u_total_variation");
      const double ri = ref ? iae / cellValue(*ref, "iae") : std::nan("");
      const double rt = ref ? tv / cellValue(*ref, "u_total_variation") : std::nan("");
      j["iae_ratio_imc_pid"] = std::isfinite(ri) ? nlohmann::json(ri) : nlohmann::json(nullptr);
      j["tv_ratio_imc_pid"] = std::isfinite(rt) ? nlohmann::json(rt) : nlohmann::json(nullptr);
      const double peak = cellValue(j, "overshoot_pct");  // peak deviation for a disturbance (metrics.md)
      csv << c.name << ',' << j["controller"].get<std::string>() << ',' << iae << ',' << tv << ','
          << cellValue(j, "settling_time") << ',' << peak << ',' << cellValue(j, "tail_u_variation") << ',' << ri << ','
          << rt;
      if (j.contains("worst_plant"))
        csv << ',' << j["worst_plant"]["k1"].get<double>() << ',' << j["worst_plant"]["k2"].get<double>() << ','
            << j["worst_plant"]["k3"].get<double>();
      else csv << ",,,";
      csv << '\n';
      table << std::left << std::setw(22) << c.name << std::setw(13) << j["controller"].get<std::string>() << std::right
            << std::setw(9) << cstr::fixed(iae, 4) << std::setw(9) << cstr::fixed(tv, 3) << std::setw(9)
            << cstr::fixed(cellValue(j, "settling_time"), 2) << std::setw(9) << cstr::fixed(peak, 2) << std::setw(9)
            << cstr::fixed(cellValue(j, "tail_u_variation"), 4) << std::setw(10) << cstr::fixed(ri, 3) << std::setw(9)
            << cstr::fixed(rt, 3) << "\n";
      rows.push_back(j);
    }
    if (o.plot) {
      const std::string png = o.out_dir + "/benchmark_" + c.name + ".png";
      try {
        plotScenario(shown, png, false);
      } catch (const std::exception& e) {
        spdlog::warn("no plot: {}", e.what());
      }
    }
  }
  table << notes.str() << "\n";
  return rows;
}

}  // namespace cstr::sim
