#include "cstr/controller_factory.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cstr/cascade_sliding_mode_controller.hpp"
#include "cstr/pid_controller.hpp"
#include "cstr/sliding_mode_controller.hpp"
#include "cstr/identifiers.hpp"
#include "cstr/model_predictive_controller.hpp"
#include "cstr/number_text.hpp"
#include "cstr/validation.hpp"

namespace cstr {

std::string_view toString(Algorithm a) noexcept {
  switch (a) {
    case Algorithm::Pid: return "pid";
    case Algorithm::ImcPid: return "imc-pid";
    case Algorithm::Smc: return "smc";
    case Algorithm::Hybrid: return "hybrid";
    case Algorithm::CascadeSmc: return "cascade-smc";
    case Algorithm::Mpc: return "mpc";
  }
  return "?";
}

namespace {

constexpr Algorithm kAlgorithms[] = {Algorithm::Pid,    Algorithm::ImcPid,     Algorithm::Smc,
                                     Algorithm::Hybrid, Algorithm::CascadeSmc, Algorithm::Mpc};
constexpr unsigned bit(Algorithm a) { return 1u << static_cast<unsigned>(a); }
constexpr unsigned kPid = bit(Algorithm::Pid), kImc = bit(Algorithm::ImcPid), kSmc = bit(Algorithm::Smc),
                   kHybrid = bit(Algorithm::Hybrid), kCascade = bit(Algorithm::CascadeSmc), kMpc = bit(Algorithm::Mpc);
constexpr unsigned kPidLike = kPid | kImc | kSmc | kHybrid;  // a PID law with a derivative term
constexpr unsigned kFeedback = kPidLike | kCascade;          // a law with gains and a setpoint weight
constexpr unsigned kEvery = kFeedback | kMpc;

struct KeyRow {
  ParameterKey key;
  unsigned algorithms;
};

// The one table of keys (cstr/controller_factory.hpp). Which algorithm each acts on follows
// resolveGains and makeController: ks only sets smc's gains (hybrid's come from IMC), lambda only
// the IMC and cascade-smc designs; cascade-smc has no derivative term, so neither kd nor n, nor
// derivative_on or anti_windup (its outer PI integrates conditionally, by its own law).
constexpr KeyRow kKeys[] = {
    {{"kp", "", true, "proportional gain"}, kFeedback},
    {{"ki", "", true, "integral gain [1/min]"}, kFeedback},
    {{"kd", "", true, "derivative gain [min]"}, kPidLike},
    {{"n", "", true, "derivative filter"}, kPidLike},
    {{"setpoint_weight", "", true, "b in [0, 1]"}, kFeedback},
    {{"u_min", "", true, "[1/min], inside the plant's range"}, kEvery},
    {{"u_max", "", true, "[1/min], inside the plant's range"}, kEvery},
    {{"lambda", "", true, "[min], re-derives the gains"}, kImc | kHybrid | kCascade},
    {{"preset", "paper|derived", true, "where the IMC gains come from"}, kImc | kHybrid},
    {{"ks", "", true, "smc's equivalent-control gain (0: 1/Kp of the model)"}, kSmc},
    {{"c", "", true, "surface slope [1/min]"}, kSmc | kHybrid},
    {{"k", "", true, "switching gain"}, kSmc | kHybrid},
    {{"phi", "", true, "boundary layer"}, kSmc | kHybrid},
    {{"surface_n", "", true, "surface derivative filter"}, kSmc | kHybrid},
    {{"switching", "sign|sat", true, ""}, kSmc | kHybrid},
    {{"eta", "", true, "inner reaching gain [1/min]"}, kCascade},
    {{"phi_ca", "", true, "inner boundary layer [mol/L]"}, kCascade},
    {{"horizon", "", true, "prediction steps N in [2, 60]"}, kMpc},
    {{"prediction_step", "", true, "h [min] in [0.005, 0.5]"}, kMpc},
    {{"move_weight", "", true, "on (delta D)^2 per step"}, kMpc},
    {{"input_weight", "", true, "on (D - u_s)^2 per step, u_s the steady D for r"}, kMpc},
    {{"terminal_weight", "", true, "on the last step's (C_B - r)^2 and (C_A - C_A,s)^2"}, kMpc},
    {{"slew", "", true, "largest change of D per sample [1/min]"}, kMpc},
    {{"observer_bandwidth", "", false, "omega of the C_Af and C_B-balance observers [1/min]"}, kMpc},
    {{"max_yield", "", true, "1: hold the most C_B left of the yield peak, whatever the setpoint; 0: track it"}, kMpc},
    {{"derivative_on", "error|measurement", false, ""}, kPidLike},
    {{"anti_windup", "none|clamping|back-calculation", false, ""}, kPidLike},
};

}  // namespace

Algorithm parseAlgorithm(std::string_view name) {
  if (name == "pid") return Algorithm::Pid;
  if (name == "imc-pid") return Algorithm::ImcPid;
  if (name == "smc") return Algorithm::Smc;
  if (name == "hybrid") return Algorithm::Hybrid;
  if (name == "cascade-smc") return Algorithm::CascadeSmc;
  if (name == "mpc") return Algorithm::Mpc;
  throw ParameterError("algorithm = '" + std::string(name) +
                       "' is unknown; allowed: pid, imc-pid, smc, hybrid, cascade-smc, mpc");
}

namespace {
const KeyRow* findKey(std::string_view key) {
  const auto it = std::find_if(std::begin(kKeys), std::end(kKeys), [&](const auto& k) { return k.key.name == key; });
  return it == std::end(kKeys) ? nullptr : it;
}
[[noreturn]] void throwUnknownKey(std::string_view key) {
  std::string all;
  for (const auto& k : kKeys) all += (all.empty() ? "" : ", ") + std::string(k.key.name);
  throw ParameterError("unknown parameter '" + std::string(key) + "'; allowed: " + all);
}
}  // namespace

void ControllerConfig::set(std::string_view key, std::string_view value) {
  if (key == "preset") {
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
  } else if (findKey(key) == nullptr) {
    throwUnknownKey(key);
  } else {
    set(key, parseFiniteNumber(key, value));
  }
}

void ControllerConfig::set(std::string_view key, double value) {
  requireFinite(key, value);
  auto num = [&] { return value; };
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
  else if (key == "horizon") {
    const double v = num();
    requireInRange(key, v, 2.0, 60.0);
    if (v != std::round(v)) throw ParameterError(formatRangeError(key, v, "a whole number in [2, 60]"));
    mpc.horizon = static_cast<int>(v);
  } else if (key == "prediction_step") mpc.prediction_step = num();
  else if (key == "move_weight") mpc.move_weight = num();
  else if (key == "input_weight") mpc.input_weight = num();
  else if (key == "terminal_weight") mpc.terminal_weight = num();
  else if (key == "slew") mpc.slew = num();
  else if (key == "observer_bandwidth") mpc.observer_bandwidth = num();
  else if (key == "max_yield") mpc.max_yield = num();
  else if (key == "setpoint_weight") {
    const double b = num();
    requireInRange(key, b, 0.0, 1.0);
    setpoint_weight = b;
  } else {
    const auto row = findKey(key);
    if (row == nullptr) throwUnknownKey(key);
    throw ParameterError(std::string(key) + " takes a word, not the number " + significant(value) +
                         "; allowed: " + std::string(row->key.choices));
  }
}

std::vector<const ParameterKey*> parameterKeys(Algorithm a) {
  std::vector<const ParameterKey*> out;
  for (const auto& k : kKeys)
    if (k.algorithms & bit(a)) out.push_back(&k.key);
  return out;
}

namespace {

std::string keyList(Algorithm a, bool live_only, bool with_choices) {
  std::string list;
  for (const ParameterKey* k : parameterKeys(a)) {
    if (live_only && !k->live) continue;
    list += (list.empty() ? "" : ", ") + std::string(k->name);
    if (with_choices && !k->choices.empty()) list += "=" + std::string(k->choices);
  }
  return list;
}

}  // namespace

void requireParameterKey(Algorithm a, std::string_view key, bool live) {
  const auto keys = parameterKeys(a);
  const auto it = std::find_if(keys.begin(), keys.end(), [&](const ParameterKey* k) { return k->name == key; });
  const std::string name(toString(a));
  if (it != keys.end() && (!live || (*it)->live)) return;
  if (it != keys.end())
    throw ParameterError(std::string(key) + " cannot be changed while the controller runs; the live keys of " + name +
                         " are " + keyList(a, true, false) + "; restart it with --set " + std::string(key) + "=...");
  throw ParameterError("unknown parameter '" + std::string(key) + "' for " + name +
                       "; allowed: " + keyList(a, live, false));
}

std::string parameterKeysHelp(bool live) {
  std::string out;
  for (Algorithm a : kAlgorithms) {
    std::string name(toString(a));
    out += "  " + name + std::string(13 - name.size(), ' ') + keyList(a, live, true) + "\n";
  }
  std::string meaning, start_only;
  for (const auto& k : kKeys) {
    if (!k.key.meaning.empty())
      meaning += (meaning.empty() ? "" : "; ") + std::string(k.key.name) + ": " + std::string(k.key.meaning);
    if (live && !k.key.live)
      start_only += (start_only.empty() ? "" : ", ") + std::string(k.key.name) + "=" +
                    (k.key.choices.empty() ? std::string("N") : std::string(k.key.choices));  // N: a number
  }
  out += "Meaning: " + meaning + ".\n";
  if (!start_only.empty()) out += "Set at start only (cstr-controller --set): " + start_only + ".\n";
  return out;
}

bool takesChoice(std::string_view key) noexcept {
  const KeyRow* row = findKey(key);
  return row != nullptr && !row->key.choices.empty();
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
  mpc.validate();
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
    case Algorithm::Mpc: return {};  // no gains: the plan is the QP's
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
  if (c.algorithm == Algorithm::Mpc) {
    MpcParameters p;
    p.tuning = c.mpc;
    p.guard = reactorGuard(c);  // the plan stays left of the peak by the session's own rule
    return std::make_unique<ModelPredictiveController>(p, name);
  }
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
    case Algorithm::CascadeSmc:
    case Algorithm::Mpc: break;  // above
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
