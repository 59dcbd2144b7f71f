#pragma once
// Maps a configured algorithm name and its parameters to a controller; unknown names and bad
// values are refused with a message naming the key, the value and what is allowed.
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cstr/control_session.hpp"
#include "cstr/controller.hpp"
#include "cstr/reactor_model.hpp"
#include "cstr/imc_pid_tuning.hpp"
#include "cstr/model_predictive_controller.hpp"
#include "cstr/sliding_surface.hpp"

namespace cstr {

enum class Algorithm { Pid, ImcPid, Smc, Hybrid, CascadeSmc, Mpc };
std::string_view toString(Algorithm a) noexcept;
/// Throws ParameterError for an unknown name; allowed: pid, imc-pid, smc, hybrid, cascade-smc, mpc.
Algorithm parseAlgorithm(std::string_view name);

enum class GainPreset { Paper, Derived };

struct ControllerConfig {
  Algorithm algorithm = Algorithm::Hybrid;
  GainPreset preset = GainPreset::Derived;  // where IMC gains come from (imc-pid, hybrid)
  double lambda = 0.5;                      // IMC filter time constant [min]
  std::optional<PidGains> gains;            // explicit gains override the preset/algorithm default
  double ks = 0.0;                          // SMC equivalent-control gain; 0 = 1/Kp of the model
  SlidingModeParameters smc;
  // cascade-smc (docs/sliding-mode-design.md): reaching gain [mol/(L min)] and boundary layer on
  // sigma = C_A - C_A* [mol/L]; phi_ca / eta = 0.05 min is the inner loop's time constant.
  double eta = 5.0;
  double phi_ca = 0.25;
  MpcTuning mpc;  // mpc (docs/mpc.md): horizon, prediction step, weights, slew per sample
  double derivative_filter_n = 0.0;
  // Unset: on the measurement (a setpoint step does not kick D through Kd or the surface's de/dt);
  // the paper study sets the paper's form, on the error (scenario.cpp).
  std::optional<DerivativeOn> derivative_on;
  // b of the proportional term Kp (b r - y) (and of cascade-smc's outer C_A*); unset: from the
  // model (resolveSetpointWeight), the paper study: 1.
  std::optional<double> setpoint_weight;
  AntiWindup anti_windup = AntiWindup::Clamping;
  InputLimits limits{0.0, 5.0};
  VanDeVusseParams model;

  /// Sets one key of the table below from text, whatever the algorithm (start-up defaults and
  /// cstr-sim's --set apply to every algorithm alike; requireParameterKey says which keys act on
  /// one). Throws ParameterError naming key and value.
  void set(std::string_view key, std::string_view value);
  /// The same for a number: the numeric keys take it as it is (no text round trip); a key that
  /// takes a word (takesChoice) or an unknown one throws ParameterError, as a non-finite value does.
  void set(std::string_view key, double value);
  void validate() const;
};

/// One key of ControllerConfig::set. The one table of them (controller_factory.cpp) says which
/// algorithms each acts on: the controller refuses the others by it, and cstrctl and
/// cstr-controller list them from it.
struct ParameterKey {
  std::string_view name;
  std::string_view choices;  // "sign|sat" for a word; empty for a number
  bool live;                 // a running controller takes it (cstrctl tune); else at start only (--set)
  std::string_view meaning;  // for people: unit, range, what it re-derives
};

/// The keys that act on `a`, in the table's order (live and start-only ones).
[[nodiscard]] std::vector<const ParameterKey*> parameterKeys(Algorithm a);

/// Throws ParameterError unless `key` acts on `a` (and, if `live`, a running controller takes it),
/// naming the key and only a's keys: "unknown parameter 'nosuch' for pid; allowed: kp, ...".
void requireParameterKey(Algorithm a, std::string_view key, bool live);

/// The keys by algorithm, one line each (choices as key=a|b), then what each means: the help of
/// cstrctl tune (`live`) and of cstr-controller --set.
[[nodiscard]] std::string parameterKeysHelp(bool live);

/// Whether `key` takes a word (preset, switching, derivative_on, anti_windup) rather than a
/// number: clients check a value's form with it before anything is sent.
[[nodiscard]] bool takesChoice(std::string_view key) noexcept;

/// The PID gains the config resolves to (the continuous part for smc/hybrid, the outer loop's
/// IMC-PI on C_B for cascade-smc).
PidGains resolveGains(const ControllerConfig& c);

/// Where the config takes the derivative (and the sliding surface's de/dt): unset = measurement.
DerivativeOn resolveDerivativeOn(const ControllerConfig& c);

/// The setpoint weight b in [0, 1] the config resolves to: its explicit value, else the largest b
/// for which the first move of D on a setpoint step, b G0 dr plus the switching term's, is at
/// most the steady-state change of D that the step needs, for every step on the low-D branch above
/// 0.8 C_B,s (the plant's gain dC_B/dD is largest at 0.8 C_B,s). G0 is the law's instantaneous gain from
/// b r to D: Kp, or for cascade-smc Kc eta / (phi_ca (C_Af,s - C_A,s)). 0 with sign switching:
/// K sgn(S) alone moves D by K at any step (2K when S had the other sign).
double resolveSetpointWeight(const ControllerConfig& c);

std::unique_ptr<Controller> makeController(const ControllerConfig& c);

/// The yield-peak guard of a law that drives this reactor, as cstr-controller and the historian's
/// re-execution both run it (ControlSession's third argument): the config's model and limits.
PeakGuardRules reactorGuard(const ControllerConfig& c);

}  // namespace cstr
