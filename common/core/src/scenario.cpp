#include "cstr/scenario.hpp"

#include <iomanip>
#include <sstream>

#include "cstr/validation.hpp"

namespace cstr {

std::vector<std::string> scenarioNames() {
  return {"paper", "step-up", "step-down", "unreachable", "disturbance", "disturbance-down"};
}

namespace {
void requireReachable(const VanDeVusseParams& p, double caf, double cb, const InputLimits& lim) {
  const ReachableSet r = reachableSet(p, caf, std::max(0.0, lim.u_min), lim.u_max);
  if (r.contains(cb)) return;
  std::ostringstream os;
  os << std::setprecision(4) << "setpoint C_B = " << cb << " mol/L is unreachable: at C_Af = " << caf
     << " mol/L and D in [" << std::max(0.0, lim.u_min) << ", " << lim.u_max << "] 1/min the steady state C_B(D) "
     << "spans [" << r.cb_lo << ", " << r.cb_hi << "] (maximum at D = " << r.d_at_max << " 1/min); allowed: ["
     << r.cb_lo << ", " << r.cb_hi << "]";
  throw ParameterError(os.str());
}
}  // namespace

ScenarioDefinition makeScenario(std::string_view name, const ScenarioOptions& o) {
  requirePositive("dt", o.dt);
  requirePositive("u_max", o.u_max);
  o.model.validate();
  const ReactorState xs = steadyState(o.model, o.model.d_s, o.model.caf_s);
  ScenarioDefinition s;
  s.name = std::string(name);
  s.spec.dt = o.dt;
  s.spec.delay_samples = o.delay_samples;
  s.spec.noise_sd_cb = o.noise_sd_cb;
  s.spec.noise_sd_ca = o.noise_sd_ca;
  s.x0 = xs;
  s.limits = {0.0, o.u_max};
  if (name == "paper") {
    s.description = "paper study: unit setpoint step on the linearised model, deviation variables";
    s.plant = PlantKind::Linear;
    s.paper_form = true;
    s.spec.t_end = 20.0;
    s.spec.setpoint = {0.0, 1.0, 0.0};
    s.spec.caf = {0.0, 0.0, 0.0};
    s.spec.u_initial = 0.0;
    // The paper's Simulink study has no saturation; physical_limits keeps D = D_s + u in [0, u_max].
    s.limits = o.physical_limits ? InputLimits{-o.model.d_s, o.u_max - o.model.d_s} : InputLimits::unbounded();
  } else if (name == "step-up" || name == "step-down" || name == "unreachable") {
    const double target = o.setpoint != 0.0 ? o.setpoint : name == "step-up" ? 1.2 : name == "step-down" ? 1.0 : 1.3;
    s.description = "nonlinear plant, setpoint step C_B " + std::to_string(xs.cb) + " -> " + std::to_string(target);
    s.plant = PlantKind::Nonlinear;
    s.spec.t_end = name == "unreachable" ? 20.0 : 15.0;
    s.spec.setpoint = {xs.cb, target, 1.0};
    s.spec.caf = {o.model.caf_s, o.model.caf_s, 0.0};
    s.spec.u_initial = o.model.d_s;
    if (!o.allow_unreachable) requireReachable(o.model, o.model.caf_s, target, s.limits);
  } else if (name == "disturbance" || name == "disturbance-down") {
    const double caf_after = o.model.caf_s + (name == "disturbance" ? 1.0 : -1.0);
    std::ostringstream d;
    d << "nonlinear plant, feed step C_Af " << o.model.caf_s << " -> " << caf_after << " mol/L at constant setpoint";
    s.description = d.str();
    s.plant = PlantKind::Nonlinear;
    s.spec.t_end = 15.0;
    s.spec.setpoint = {xs.cb, xs.cb, 0.0};
    s.spec.caf = {o.model.caf_s, caf_after, 1.0};
    s.spec.u_initial = o.model.d_s;
    s.regulatory = true;
  } else {
    throw ParameterError(
        "scenario = '" + std::string(name) +
        "' is unknown; allowed: paper, step-up, step-down, unreachable, disturbance, disturbance-down");
  }
  if (o.t_end > 0.0) s.spec.t_end = o.t_end;
  if (o.plant_model && s.plant == PlantKind::Nonlinear) {
    // Start where the mismatched plant holds the nominal C_B (the low-D branch, left of the peak).
    o.plant_model->validate();
    const auto d0 = inputsForSetpoint(*o.plant_model, o.model.caf_s, xs.cb);
    if (d0.empty()) {
      std::ostringstream os;
      os << "plant model mismatch: the plant cannot hold C_B = " << xs.cb << " mol/L at C_Af = " << o.model.caf_s;
      throw ParameterError(os.str());
    }
    s.spec.u_initial = d0.front();
    s.x0 = steadyState(*o.plant_model, d0.front(), o.model.caf_s);
  }
  return s;
}

std::unique_ptr<Plant> makePlant(const ScenarioDefinition& s, const ScenarioOptions& o) {
  if (s.plant == PlantKind::Linear)
    return std::make_unique<LinearPlant>(linearize(o.model, operatingPoint(o.model, o.model.d_s, o.model.caf_s)));
  return std::make_unique<NonlinearReactorPlant>(o.plant_model.value_or(o.model), s.x0, o.cvode);
}

StepMetrics computeMetrics(const ScenarioDefinition& s, const std::vector<ClosedLoopSample>& tr) {
  std::vector<double> t, y, r, u;
  t.reserve(tr.size());
  y.reserve(tr.size());
  r.reserve(tr.size());
  u.reserve(tr.size());
  for (const auto& x : tr) {
    t.push_back(x.t);
    y.push_back(x.y);
    r.push_back(x.r);
    u.push_back(x.u);
  }
  if (s.regulatory) return disturbanceMetrics(t, y, r, u, s.spec.caf.t_switch);
  return stepMetrics(t, y, r, u, {s.spec.setpoint.t_switch, tr.front().y, s.spec.setpoint.after});
}

ScenarioResult runScenario(const ScenarioDefinition& s, const ScenarioOptions& o, ControllerConfig config,
                           std::string label) {
  config.model = o.model;
  config.limits = s.limits;
  if (s.paper_form) {
    if (!config.derivative_on) config.derivative_on = DerivativeOn::Error;  // eq. 30 as printed
    if (!config.setpoint_weight) config.setpoint_weight = 1.0;
  }
  if (config.algorithm == Algorithm::CascadeSmc && s.plant == PlantKind::Linear)
    throw ParameterError(
        "cascade-smc needs absolute C_A and C_B (its equivalent control is the nonlinear model, "
        "eq. SM-3); scenario '" +
        s.name + "' is the linear plant in deviation variables");
  if (config.algorithm == Algorithm::Mpc && s.plant == PlantKind::Linear)
    throw ParameterError("mpc needs absolute C_A and C_B (it predicts with the nonlinear model); scenario '" + s.name +
                         "' is the linear plant in deviation variables");
  auto controller = makeController(config);
  auto plant = makePlant(s, o);
  ScenarioResult res{s.name, std::move(label), runClosedLoop(*plant, *controller, s.spec), {}};
  res.metrics = computeMetrics(s, res.trajectory);
  return res;
}

}  // namespace cstr
