#pragma once
// `cstr-sim economic` (issue 26): mpc's economic mode (max_yield) against a fixed setpoint held by
// cascade-smc, through an unmeasured feed ramp C_Af 9 -> 11 mol/L: the product each gives up
// against the most the plant holds at every instant's feed (cstr/economic_study.hpp). docs/mpc.md.
#include <functional>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "cstr/economic_study.hpp"
#include "cstr/scenario.hpp"

namespace cstr::sim {

struct EconomicOptions {
  VanDeVusseParams model;
  FeedRamp ramp;  // the experiment; its setpoint is the fixed-setpoint cases' C_B
  std::string out_dir;
  bool plot = true;
};

/// Runs the cases (mpc max_yield, cascade-smc and mpc at the fixed setpoint), each as cstr-controller
/// runs it (ControlSession with the yield-peak guard). config(label) builds the controller's config.
/// Writes <out_dir>/economic-<label>.csv and economic.png; prints a table; returns the rows.
nlohmann::json runEconomic(const EconomicOptions& o, const std::function<ControllerConfig(const std::string&)>& config,
                           std::ostream& table);

}  // namespace cstr::sim
