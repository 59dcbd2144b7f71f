#pragma once
// The controller benchmark of cstr-sim (`cstr-sim benchmark`, issue 15): every controller side by
// side on feed disturbances, setpoint steps, a model-mismatch grid, measurement noise and a
// command dead time. Results in docs/sliding-mode-design.md.
#include <functional>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "cstr/scenario.hpp"

namespace cstr::sim {

struct BenchmarkOptions {
  ScenarioOptions base;           // model, dt, CVODE, limits as for every scenario
  std::size_t delay_samples = 3;  // the dead-time case (2 to 3 samples is what netem's 10 ms gave)
  double noise_sd = 0.002;        // [mol/L] on C_B and C_A
  double mismatch = 0.2;          // plant k1, k2, k3 at (1 -+ mismatch) x the model's
  std::string out_dir;
  bool plot = true;
};

/// Runs every case for every label; config(label, scenario) builds the controller's config.
/// Writes <out_dir>/benchmark.csv (one row per case and controller), per-case trajectory CSVs and
/// PNGs; returns the rows as JSON.
nlohmann::json runBenchmark(const BenchmarkOptions& o, const std::vector<std::string>& labels,
                            const std::function<ControllerConfig(const std::string&, const std::string&)>& config,
                            std::ostream& table);

}  // namespace cstr::sim
