#include "cstr/controller_factory.hpp"

#include <algorithm>
#include <string>

#include "cstr/cascade_sliding_mode_controller.hpp"
#include "cstr/pid_controller.hpp"
#include "cstr/sliding_mode_controller.hpp"
#include "cstr/identifiers.hpp"
#include "cstr/validation.hpp"

namespace cstr {

std::string_view toString(Algorithm a) noexcept {
  switch (a) {
    case Algorithm::Pid: return "pid";
    case Algorithm::ImcPid: return "imc-pid";
    case Algorithm::Smc: return "smc";
    case Algorithm::Hybrid: return "hybrid";
    case Algorithm::CascadeSmc: return "cascade-smc";
  }
  return "?";
}

Algorithm parseAlgorithm(std::string_view name) {
  if (name == "pid") return Algorithm::Pid;
  if (name == "imc-pid") return Algorithm::ImcPid;
  if (name == "smc") return Algorithm::Smc;
  if (name == "hybrid") return Algorithm::Hybrid;
  if (name == "cascade-smc") return Algorithm::CascadeSmc;
  throw ParameterError("algorithm = '" + std::string(name) +
                       "' is unknown; allowed: pid, imc-pid, smc, hybrid, cascade-smc");
}

void ControllerConfig::set(std::string_view key, std::string_view value) {
  auto num = [&] { return parseFiniteNumber(key, value); };
  auto gain = [&]() -> PidGains& {
    if (!gains) gains = resolveGains(*this);
    return *gains;
  };
  if (key == "kp") gain().kp = num();
  else if (key == "ki") gain().ki = num();
  else if (key == "kd") gain().kd = num();
  else if (key == "lambda") {
    lambda = num();
    gains.reset();
  } else if (key == "ks") ks = num();
  else if (key == "c") smc.c = num();
  else if (key == "k") smc.k = num();
  else if (key == "phi") smc.phi = num();
  else if (key == "surface_n") smc.derivative_filter_n = num();
  else if (key == "n") derivative_filter_n = num();
  else if (key == "u_min") limits.u_min = num();
  else if (key == "u_max") limits.u_max = num();
  else if (key == "eta") eta = num();
  else if (key == "phi_ca") phi_ca = num();
  else if (key == "setpoint_weight") {
    const double b = num();
    requireInRange(key, b, 0.0, 1.0);
    setpoint_weight = b;
  } else if (key == "preset") {
    if (value == "paper") preset = GainPreset::Paper;
    else if (value == "derived") preset = GainPreset::Derived;
    else throw ParameterError("preset = '" + std::string(value) + "' is unknown; allowed: paper, derived");
  } else if (key == "switching") {
    if (value == "sign") smc.switching = SwitchingFunction::Sign;
    else if (value == "sat" || value == "boundary-layer") smc.switching = SwitchingFunction::BoundaryLayer;
    else throw ParameterError("switching = '" + std::string(value) + "' is unknown; allowed: sign, sat");
  } else if (key == "derivative_on") {
    if (value == "error") derivative_on = DerivativeOn::Error;
    else if (value == "measurement") derivative_on = DerivativeOn::Measurement;
    else throw ParameterError("derivative_on = '" + std::string(value) + "' is unknown; allowed: error, measurement");
  } else if (key == "anti_windup") {
    if (value == "none") anti_windup = AntiWindup::None;
    else if (value == "clamping") anti_windup = AntiWindup::Clamping;
    else if (value == "back-calculation") anti_windup = AntiWindup::BackCalculation;
    else
      throw ParameterError("anti_windup = '" + std::string(value) +
                           "' is unknown; allowed: none, clamping, back-calculation");
  } else {
    throw ParameterError("unknown parameter '" + std::string(key) +
                         "'; allowed: kp, ki, kd, lambda, preset, ks, c, k, phi, switching, n, surface_n, "
                         "derivative_on, anti_windup, setpoint_weight, u_min, u_max, eta, phi_ca");
  }
}

bool takesChoice(std::string_view key) noexcept {
  return key == "preset" || key == "switching" || key == "derivative_on" || key == "anti_windup";
}

void ControllerConfig::validate() const {
  requirePositive("lambda", lambda);
  requireNonNegative("ks", ks);
  requireNonNegative("n", derivative_filter_n);
  smc.validate();
  requirePositive("eta", eta);
  requirePositive("phi_ca", phi_ca);
  if (setpoint_weight) requireInRange("setpoint_weight", *setpoint_weight, 0.0, 1.0);
  limits.validate();
  model.validate();
  const PidGains g = resolveGains(*this);
  requireNonNegative("kp", g.kp);
  requireNonNegative("ki", g.ki);
  requireNonNegative("kd", g.kd);
  if (algorithm == Algorithm::CascadeSmc && g.kd != 0.0)
    throw ParameterError(formatRangeError("kd", g.kd, "0 (cascade-smc has no derivative term)"));
}

PidGains resolveGains(const ControllerConfig& c) {
  if (c.gains) return *c.gains;
  switch (c.algorithm) {
    case Algorithm::Pid: return paperZieglerNicholsGains();
    case Algorithm::Smc: {
      double ks = c.ks;
      if (ks == 0.0) {
        const auto g = transferFunction(linearize(c.model, operatingPoint(c.model, c.model.d_s, c.model.caf_s)), 0);
        ks = 1.0 / g.dcGain();
      }
      return {ks, ks * c.smc.c, 0.0};
    }
    case Algorithm::CascadeSmc: return cascadeOuterGains(c.model, c.lambda);
    case Algorithm::ImcPid:
    case Algorithm::Hybrid:
      return c.preset == GainPreset::Paper ? ImcPidTuning::paperPrinted()
                                           : ImcPidTuning::derivedFromModel(c.model, c.lambda);
  }
  return {};
}

DerivativeOn resolveDerivativeOn(const ControllerConfig& c) {
  return c.derivative_on.value_or(DerivativeOn::Measurement);
}

double resolveSetpointWeight(const ControllerConfig& c) {
  if (c.setpoint_weight) return *c.setpoint_weight;
  const VanDeVusseParams& m = c.model;
  const ReactorState xs = steadyState(m, m.d_s, m.caf_s);
  // C_B(D) is concave on the low-D branch: its slope K = dC_B/dD is largest at the window's lowest
  // C_B, so 1/K_max there is the smallest steady-state move of D per unit step of any step inside.
  // (K at the design point would not do: K(0.95) is twice K(1.117), and b = 1/(Kp K_s) lets a step
  // 1.0 -> 0.9 kick D by 1.9 times the 0.089 1/min it needs.) Ki dt dr is left out: < 3 % at 0.01 min.
  constexpr double kWindowBelow = 0.2;
  const auto d_window = inputsForSetpoint(m, m.caf_s, (1.0 - kWindowBelow) * xs.cb);
  if (d_window.empty()) return 1.0;  // no low branch below the design point: nothing to weigh against
  const double d_lo = d_window.front();
  const double k_max = transferFunction(linearize(m, operatingPoint(m, d_lo, m.caf_s)), 0).dcGain();
  const PidGains g = resolveGains(c);
  double instant = g.kp;   // dD/d(b r) in the step's first sample (C_B has not moved yet)
  double switching = 0.0;  // dU_D/dr in that sample
  if (c.algorithm == Algorithm::CascadeSmc) instant = g.kp * c.eta / (c.phi_ca * (m.caf_s - xs.ca));  // eq. SM-4
  if (c.algorithm == Algorithm::Smc || c.algorithm == Algorithm::Hybrid) {
    if (c.smc.switching == SwitchingFunction::Sign) return 0.0;
    switching = c.smc.k * c.smc.c / c.smc.phi;  // S moves by c dr, inside the layer
  }
  if (!(instant > 0.0)) return 1.0;
  return std::clamp((1.0 / k_max - switching) / instant, 0.0, 1.0);
}

std::unique_ptr<Controller> makeController(const ControllerConfig& c) {
  c.validate();
  PidParameters pid;
  pid.gains = resolveGains(c);
  pid.derivative_filter_n = c.derivative_filter_n;
  pid.derivative_on = resolveDerivativeOn(c);
  pid.setpoint_weight = resolveSetpointWeight(c);
  pid.anti_windup = c.anti_windup;
  pid.limits = c.limits;
  const std::string name(toString(c.algorithm));
  if (c.algorithm == Algorithm::CascadeSmc) {
    CascadeSmcParameters p;
    p.outer = pid.gains;
    p.setpoint_weight = pid.setpoint_weight;
    p.eta = c.eta;
    p.phi = c.phi_ca;
    p.model = c.model;
    p.limits = c.limits;
    return std::make_unique<CascadeSlidingModeController>(p, name);
  }
  switch (c.algorithm) {
    case Algorithm::Pid:
    case Algorithm::ImcPid: return std::make_unique<PidController>(pid, name);
    case Algorithm::Smc:
    case Algorithm::Hybrid: return std::make_unique<SlidingModeController>(pid, c.smc, name);
    case Algorithm::CascadeSmc: break;  // above
  }
  return nullptr;
}

PeakGuardRules reactorGuard(const ControllerConfig& c) {
  PeakGuardRules guard;
  guard.model = c.model;
  guard.limits = c.limits;
  return guard;
}

}  // namespace cstr
