#include "cstr/controller_factory.hpp"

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
  else if (key == "preset") {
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
                         "derivative_on, anti_windup, u_min, u_max, eta, phi_ca");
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

std::unique_ptr<Controller> makeController(const ControllerConfig& c) {
  c.validate();
  PidParameters pid;
  pid.gains = resolveGains(c);
  pid.derivative_filter_n = c.derivative_filter_n;
  pid.derivative_on = c.derivative_on;
  pid.anti_windup = c.anti_windup;
  pid.limits = c.limits;
  const std::string name(toString(c.algorithm));
  if (c.algorithm == Algorithm::CascadeSmc) {
    CascadeSmcParameters p;
    p.outer = pid.gains;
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
