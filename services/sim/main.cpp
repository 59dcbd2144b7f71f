// cstr-sim: the offline closed-loop studies of the paper and beyond, in-process, with the same
// core the services use.
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "cstr/imc_pid_tuning.hpp"
#include "cstr/scenario.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/validation.hpp"
#include "benchmark.hpp"
#include "economic.hpp"
#include "derivation.hpp"
#include "report.hpp"

namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

/// Every option of cstr-sim.
struct SimCommandLine {
  std::string log_level = "warn";
  std::vector<std::string> scenarios{"paper"};
  // Empty: every controller the scenario can run (cascade-smc needs the nonlinear plant's C_A).
  std::string controllers;
  std::string out_dir = "out/sim";
  std::string preset;
  std::vector<std::string> overrides;
  bool json = false;
  bool no_plot = false;
  int repeat = 1;
  bool derive = false;
  bool adams = false;
  double noise_sd = 0.0;
  double lambda = 0.5;
  cstr::ScenarioOptions opt;
  std::vector<std::string> given;  // the controllers named, once parsed
};

void declareOptions(CLI::App& app, SimCommandLine& c) {
  cstr::tooling::addCommonOptions(app, c.log_level);
  auto& opt = c.opt;
  app.add_option("scenario", c.scenarios,
                 "Scenarios to run: paper, step-up, step-down, unreachable, disturbance, disturbance-down, all; or "
                 "benchmark (every controller on feed steps, setpoint steps, a +-20 % k1/k2/k3 mismatch grid, "
                 "measurement noise and --delay-samples; docs/sliding-mode-design.md); or economic (mpc's "
                 "max_yield against a fixed setpoint (--setpoint, default 1.266) through a feed ramp C_Af 9 -> 11 "
                 "mol/L: the product each loses against the optimum; docs/mpc.md)")
      ->capture_default_str();
  app.add_option("--controller,-c", c.controllers,
                 "Comma-separated controllers: pid, imc-pid, smc, hybrid, cascade-smc, mpc (default: the first five, "
                 "and mpc in the benchmark; the paper study on the linear plant without cascade-smc and mpc, which "
                 "need absolute C_A)");
  app.add_option("--lambda", c.lambda, "IMC filter time constant lambda [min] (> 0)")->capture_default_str();
  app.add_option("--preset", c.preset,
                 "IMC gains: 'paper' (printed) or 'derived' (from the corrected model); default: paper for the "
                 "paper study, derived otherwise");
  app.add_option("--set", c.overrides, "Controller parameter key=value (repeatable), e.g. --set switching=sat");
  app.add_option("--setpoint", opt.setpoint, "Target C_B [mol/L] for the nonlinear step scenarios");
  app.add_flag("--allow-unreachable", opt.allow_unreachable,
               "Run a setpoint the plant cannot hold at steady state, to show what the controllers do");
  app.add_flag("--physical-limits", opt.physical_limits, "Paper study: keep D = D_s + u within [0, u_max]");
  app.add_option("--u-max", opt.u_max, "Upper limit of the dilution rate D [1/min]")->capture_default_str();
  app.add_option("--rtol", opt.cvode.rtol, "CVODE relative tolerance")->capture_default_str();
  app.add_option("--atol", opt.cvode.atol, "CVODE absolute tolerance")->capture_default_str();
  app.add_flag("--adams", c.adams, "CVODE: Adams-Moulton instead of BDF (the reactor is not stiff at dt = 0.01)");
  app.add_option("--dt", opt.dt, "Sample period [min]")->capture_default_str();
  app.add_option("--delay-samples", opt.delay_samples,
                 "Command transport delay in samples: what the controller computes at k, the plant applies at "
                 "k + N (the network's dead time; docs/reliability.md)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--noise", c.noise_sd, "Measurement noise sigma [mol/L] on C_B and C_A as the controllers see them")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--t-end", opt.t_end, "Simulated time [min] (default: the scenario's own)");
  app.add_option("--out-dir", c.out_dir, "Directory for CSV trajectories and PNG plots")->capture_default_str();
  app.add_flag("--json", c.json, "Print every result as a JSON array on stdout (and nothing else)");
  app.add_flag("--no-plot", c.no_plot, "Do not render PNG plots");
  app.add_flag("--derivation", c.derive,
               "Print the paper's derivation (matrices, transfer function, gains, bounds) "
               "from the corrected model and exit");
  app.add_option("--repeat", c.repeat,
                 "Benchmark: run each closed loop N times and report simulated minutes per "
                 "wall second (field sim_min_per_wall_s)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
}

std::vector<std::string> labelsFor(const SimCommandLine& c, const std::string& scenario) {
  if (!c.given.empty()) return c.given;
  if (scenario == "paper") return {"pid", "imc-pid", "smc", "hybrid"};
  if (scenario == "benchmark") return {"pid", "imc-pid", "smc", "hybrid", "cascade-smc", "mpc"};
  return {"pid", "imc-pid", "smc", "hybrid", "cascade-smc"};
}

cstr::ControllerConfig configFor(const SimCommandLine& c, const std::string& label, const std::string& scenario) {
  cstr::ControllerConfig cfg;
  cfg.algorithm = cstr::parseAlgorithm(label);
  cfg.lambda = c.lambda;
  const std::string p = c.preset.empty() ? (scenario == "paper" ? "paper" : "derived") : c.preset;
  cfg.set("preset", p);
  for (const auto& kv : c.overrides) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos) throw cstr::ParameterError("--set '" + kv + "' is not key=value");
    cfg.set(kv.substr(0, eq), kv.substr(eq + 1));
  }
  return cfg;
}

int runBenchmarkCommand(const SimCommandLine& c) {
  std::filesystem::create_directories(c.out_dir);
  cstr::sim::BenchmarkOptions b;
  b.base = c.opt;
  b.base.noise_sd_cb = b.base.noise_sd_ca = 0.0;  // noise is the benchmark's own case
  b.base.delay_samples = 0;
  if (c.opt.delay_samples > 0) b.delay_samples = c.opt.delay_samples;
  if (c.noise_sd > 0.0) b.noise_sd = c.noise_sd;
  b.out_dir = c.out_dir;
  b.plot = !c.no_plot;
  std::ostringstream table;
  const auto rows = cstr::sim::runBenchmark(
      b, labelsFor(c, "benchmark"),
      [&c](const std::string& label, const std::string& scenario) { return configFor(c, label, scenario); }, table);
  if (c.json) std::cout << rows.dump(2) << "\n";
  else std::cout << table.str() << "CSV: " << c.out_dir << "/benchmark.csv\n";
  return 0;
}

int runEconomicCommand(const SimCommandLine& c) {
  std::filesystem::create_directories(c.out_dir);
  cstr::sim::EconomicOptions e;
  e.model = c.opt.model;
  if (c.opt.setpoint != 0.0) e.ramp.setpoint = c.opt.setpoint;
  e.ramp.dt = c.opt.dt;
  e.ramp.limits = {0.0, c.opt.u_max};
  e.ramp.cvode = c.opt.cvode;
  e.out_dir = c.out_dir;
  e.plot = !c.no_plot;
  std::ostringstream table;
  const auto rows = cstr::sim::runEconomic(
      e, [&c](const std::string& label) { return configFor(c, label, "economic"); }, table);
  if (c.json) std::cout << rows.dump(2) << "\n";
  else std::cout << table.str() << "CSV: " << c.out_dir << "/economic-*.csv\n";
  return 0;
}

/// Runs every controller of one scenario; writes each trajectory's CSV and appends its JSON to `all`.
std::vector<cstr::ScenarioResult> runOneScenario(const SimCommandLine& c, const cstr::ScenarioDefinition& def,
                                                 nlohmann::json& all) {
  std::vector<cstr::ScenarioResult> results;
  for (const auto& label : labelsFor(c, def.name)) {
    const cstr::ControllerConfig cfg = configFor(c, label, def.name);
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 1; i < c.repeat; ++i) (void)cstr::runScenario(def, c.opt, cfg, label);
    results.push_back(cstr::runScenario(def, c.opt, cfg, label));
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::info("{} / {}: {} samples in {:.3f} ms", def.name, label, results.back().trajectory.size(), wall * 1e3);
    const std::string csv = c.out_dir + "/" + def.name + "_" + label + ".csv";
    cstr::sim::writeCsv(results.back(), csv);
    auto j = cstr::sim::toJson(results.back());
    j["sim_min_per_wall_s"] = def.spec.t_end * c.repeat / wall;
    j["samples"] = results.back().trajectory.size();
    all.push_back(std::move(j));
  }
  return results;
}

int runScenarios(SimCommandLine& c) {
  // "all" means every scenario, the unreachable-setpoint demonstration included: asking for it
  // by name in a list is asking for it.
  const bool every = c.scenarios.size() == 1 && c.scenarios[0] == "all";
  if (every) c.scenarios = cstr::scenarioNames();
  // Validate every scenario before running any, so a typo costs nothing.
  std::vector<cstr::ScenarioDefinition> defs;
  for (const auto& s : c.scenarios) {
    cstr::ScenarioOptions o = c.opt;
    if (every && s == "unreachable") o.allow_unreachable = true;
    defs.push_back(cstr::makeScenario(s, o));
  }
  std::filesystem::create_directories(c.out_dir);

  nlohmann::json all = nlohmann::json::array();
  for (const auto& def : defs) {
    const auto results = runOneScenario(c, def, all);
    if (!c.json) {
      std::cout << def.description << "\n";
      if (def.name == "paper") cstr::sim::printPaperTables(std::cout, results);
      cstr::sim::printMetricsTable(std::cout, results);
    }
    if (c.no_plot) continue;
    const std::string png = c.out_dir + "/" + def.name + ".png";
    try {
      cstr::sim::plotScenario(results, png, def.plant == cstr::PlantKind::Linear);
      spdlog::info("plot written to {}", png);
      if (!c.json) std::cout << "plot: " << png << "\n\n";
    } catch (const std::exception& e) {
      spdlog::warn("no plot: {}", e.what());
    }
  }
  if (c.json) std::cout << all.dump(2) << "\n";
  return 0;
}

int run(SimCommandLine& c) {
  cstr::tooling::setupLogging("cstr-sim", c.log_level);
  c.opt.cvode.stiff = !c.adams;
  if (c.derive) {
    const auto d = cstr::sim::derivation(c.opt.model, c.lambda, c.opt.u_max);
    if (c.json) std::cout << d.dump(2) << "\n";
    else cstr::sim::printDerivation(std::cout, d);
    return 0;
  }
  cstr::requirePositive("lambda", c.lambda);
  c.opt.noise_sd_cb = c.opt.noise_sd_ca = c.noise_sd;
  c.given = split(c.controllers);
  if (!c.controllers.empty() && c.given.empty())
    throw cstr::ParameterError("controller = '" + c.controllers +
                               "' is empty; allowed: pid, imc-pid, smc, hybrid, cascade-smc, mpc");
  for (const auto& l : c.given) (void)cstr::parseAlgorithm(l);
  if (c.scenarios.size() == 1 && c.scenarios[0] == "benchmark") return runBenchmarkCommand(c);
  if (c.scenarios.size() == 1 && c.scenarios[0] == "economic") return runEconomicCommand(c);
  return runScenarios(c);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-sim: closed-loop studies of the isothermal Van de Vusse CSTR (paper reproduction)", "cstr-sim"};
  SimCommandLine c;
  declareOptions(app, c);
  return cstr::tooling::runMain(app, argc, argv, [&]() -> int { return run(c); });
}
