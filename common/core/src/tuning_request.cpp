#include "cstr/tuning_request.hpp"

#include <algorithm>
#include <array>
#include <string_view>

namespace cstr {

namespace {

constexpr std::array<std::string_view, 3> kGains{"kp", "ki", "kd"};
bool isGain(std::string_view k) { return std::find(kGains.begin(), kGains.end(), k) != kGains.end(); }

// Request keys that re-derive the gains rather than act themselves: the retune carries their
// effect as kp, ki, kd.
bool actsThroughGains(std::string_view k) { return k == "lambda" || k == "ks" || k == "preset"; }

// Declared parameters ControllerConfig takes under the same name (the others: `late`).
constexpr std::array<std::string_view, 9> kConfigKeys{"lambda", "ks",        "c",     "k",    "phi",
                                                      "n",      "surface_n", "u_min", "u_max"};
bool isConfigKey(std::string_view k) {
  return std::find(kConfigKeys.begin(), kConfigKeys.end(), k) != kConfigKeys.end();
}

}  // namespace

TuningPlan planTuning(const ControllerConfig& current, const std::vector<RequestedParameter>& request, double period) {
  TuningPlan plan{current, {}, {}};
  ControllerConfig& trial = plan.config;
  for (const auto& p : request) {
    // Only this algorithm's live keys: ControllerConfig::set takes every algorithm's, and a key
    // another law has (lambda on pid) would silently reset the gains in force.
    requireParameterKey(trial.algorithm, p.name, true);
    if (!p.text.empty()) trial.set(p.name, std::string_view(p.text));
    else trial.set(p.name, p.value);
  }
  (void)makeController(trial);
  plan.verdict = TuningBounds{}.check(trial, period);
  for (const auto& p : request) {
    if (actsThroughGains(p.name) || isGain(p.name)) continue;
    if (p.name == "switching") {
      plan.changes.emplace_back("boundary_layer", trial.smc.switching == SwitchingFunction::BoundaryLayer ? 1.0 : 0.0);
      continue;
    }
    plan.changes.emplace_back(p.name, p.value);
  }
  const PidGains before = resolveGains(current), after = resolveGains(trial);
  if (before.kp != after.kp) plan.changes.emplace_back("kp", after.kp);
  if (before.ki != after.ki) plan.changes.emplace_back("ki", after.ki);
  if (before.kd != after.kd) plan.changes.emplace_back("kd", after.kd);
  return plan;
}

DeclaredController declaredController(Algorithm algorithm, const ParameterValues& declared) {
  DeclaredController d;
  ControllerConfig& cfg = d.config;
  cfg.algorithm = algorithm;
  const auto declares = [&](std::string_view key) {
    return std::any_of(declared.begin(), declared.end(), [&](const auto& p) { return p.first == key; });
  };
  if (!declares("derivative_on_measurement") && algorithm != Algorithm::CascadeSmc)
    cfg.derivative_on = DerivativeOn::Error;
  if (!declares("setpoint_weight")) cfg.setpoint_weight = 1.0;
  for (const auto& [k, v] : declared) {
    if (isGain(k)) continue;
    if (k == "boundary_layer")
      cfg.smc.switching = v != 0.0 ? SwitchingFunction::BoundaryLayer : SwitchingFunction::Sign;
    else if (k == "derivative_on_measurement")
      cfg.derivative_on = v != 0.0 ? DerivativeOn::Measurement : DerivativeOn::Error;
    else if (isConfigKey(k)) cfg.set(k, v);
    else d.late.emplace_back(k, v);
  }
  for (const auto g : kGains)
    for (const auto& [k, v] : declared)
      if (k == g) cfg.set(k, v);
  return d;
}

}  // namespace cstr
