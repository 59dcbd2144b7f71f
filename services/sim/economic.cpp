#include "economic.hpp"

#include "cstr/controller_factory.hpp"
#include "cstr/number_text.hpp"
#include "report.hpp"

namespace cstr::sim {

namespace {
struct Case {
  std::string label;      // in the table and the file names
  std::string algorithm;  // what config() builds
  bool max_yield = false;
};
}  // namespace

nlohmann::json runEconomic(const EconomicOptions& o, const std::function<ControllerConfig(const std::string&)>& config,
                           std::ostream& table) {
  const FeedRamp& ramp = o.ramp;
  const std::string at = fixed(ramp.setpoint, 3);
  const std::vector<Case> cases{
      {"mpc max_yield", "mpc", true}, {"cascade-smc at " + at, "cascade-smc", false}, {"mpc at " + at, "mpc", false}};
  std::vector<ScenarioResult> results;
  nlohmann::json rows = nlohmann::json::array();
  table << "Economic mode through an unmeasured feed ramp C_Af " << ramp.feed_from << " -> " << ramp.feed_to
        << " mol/L (" << ramp.ramp_start << " to " << ramp.ramp_end
        << " min), each law behind ControlSession with the yield-peak guard\n"
        << "product lost against the optimum C_B*(C_Af(t)) over [" << ramp.ramp_start << ", " << ramp.t_end
        << "] min:\n\n"
        << "| case | lost [mol min/L] | lost [% of optimum] | C_B at " << ramp.t_end << " min | optimum there | "
        << "ratio to mpc max_yield |\n|---|---|---|---|---|---|\n";
  double reference = 0.0;
  for (const auto& c : cases) {
    ControllerConfig cfg = config(c.algorithm);
    cfg.model = o.model;
    cfg.limits = ramp.limits;
    if (c.max_yield) cfg.set("max_yield", "1");
    auto law = makeController(cfg);
    results.push_back({"economic", c.label, runFeedRamp(o.model, *law, ramp), {}});
    const auto& run = results.back().trajectory;
    const YieldLoss loss = yieldLoss(o.model, run, ramp.ramp_start, ramp.t_end);
    if (reference == 0.0) reference = loss.lost;
    const double best = maximumProduct(o.model, run.back().caf).cb;
    table << "| " << c.label << " | " << significant(loss.lost, 4) << " | " << fixed(100.0 * loss.fraction(), 3)
          << " | " << fixed(run.back().y, 4) << " | " << fixed(best, 4) << " | "
          << fixed(reference > 0.0 ? loss.lost / reference : 0.0, 2) << " |\n";
    rows.push_back({{"case", c.label},
                    {"lost", loss.lost},
                    {"optimum", loss.optimum},
                    {"lost_fraction", loss.fraction()},
                    {"c_b_end", run.back().y},
                    {"optimum_end", best}});
    if (!o.out_dir.empty()) {
      std::string file = c.label;
      for (char& ch : file)
        if (ch == ' ') ch = '-';
      writeCsv(results.back(), o.out_dir + "/economic-" + file + ".csv");
    }
  }
  if (o.plot && !o.out_dir.empty()) plotScenario(results, o.out_dir + "/economic.png", false);
  return rows;
}

}  // namespace cstr::sim
