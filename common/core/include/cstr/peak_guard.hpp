#pragma once
// PeakGuard: where the yield peak is, which branch the loop is on, and what the loop may do
// about it. The process has input multiplicity: C_B(D) at steady state rises to a maximum at
// D* (C_Af) and falls beyond it, so every C_B below the maximum is held by two dilution rates and
// the gain dC_B/dD changes sign at D*. Every shipped law is designed on the low branch (positive
// gain): past D* it drives D the wrong way, to its upper limit, and stays there (the loop is
// lost for good). The guard keeps every law left of the peak:
// - the law's upper limit is u_limit = min(u_max, (1 - margin) D*): it never crosses the peak;
// - a setpoint above what u_limit holds (C_B at u_limit) is clamped to it: the loop holds the
//   reachable maximum and says so (the supervisor's setpoint.unreachable alarm), never winds up;
// - found past the peak anyway (a start-up or restart there, another controller's output), the
//   cap descends from the applied D at recovery_rate, so the law steers back without a jump.
// It is a pure function of one sample (requested setpoint, C_Af, applied D): the controller, the
// supervisor, cstrctl watch, the HMI and the historian's re-execution compute the same numbers
// from the same measurement, so "the setpoint in force" means one thing everywhere.
#include "cstr/controller.hpp"
#include "cstr/reactor_model.hpp"

namespace cstr {

struct PeakGuardRules {
  VanDeVusseParams model;
  InputLimits limits{0.0, 5.0};  // the actuator's range [1/min]
  // 3 % of D* costs 2e-4 mol/L of C_B at the peak (C_B(D) is flat there) and keeps the loop on
  // the low branch through the estimate's error: D* moves only from 1.285 to 1.299 1/min as C_Af
  // goes from 9 to 11 mol/L.
  double margin = 0.03;
  double recovery_rate = 5.0;  // [1/min per min]: the cap's descent when found past the limit
  void validate() const;       // throws ParameterError naming the field and its range
};

enum class Branch { Low, High };
const char* toString(Branch b) noexcept;  // "low", "high"

struct PeakAssessment {
  double caf = 0.0;             // the feed concentration assessed [mol/L]
  double d_peak = 0.0;          // D* [1/min]: the input of maximum C_B at this C_Af
  double cb_peak = 0.0;         // the maximum C_B [mol/L]
  double u_limit = 0.0;         // the law's upper limit in steady operation [1/min]
  double cb_limit = 0.0;        // steady C_B at u_limit: the highest setpoint the loop holds [mol/L]
  double requested = 0.0;       // the setpoint asked for [mol/L]
  double setpoint = 0.0;        // the setpoint in force: requested, clamped to [0, cb_limit]
  double u_cap = 0.0;           // the cap on the law's output this sample [1/min] (>= u_limit)
  Branch branch = Branch::Low;  // of the applied D
  [[nodiscard]] bool clamped() const noexcept { return setpoint < requested; }
  [[nodiscard]] bool recovering() const noexcept { return u_cap > u_limit; }
};

class PeakGuard {
 public:
  explicit PeakGuard(PeakGuardRules rules);

  /// The assessment of one sample: C_Af in force or estimated [mol/L], the requested C_B setpoint
  /// [mol/L], the D the plant applied over the last period [1/min], the period dt [min].
  [[nodiscard]] PeakAssessment assess(double caf, double requested, double u_applied, double dt) const;
  /// The steady C_B the guarded loop can hold at this C_Af: [C_B(u_min), cb_limit] [mol/L].
  [[nodiscard]] ReachableSet reachable(double caf) const;
  [[nodiscard]] const PeakGuardRules& rules() const noexcept { return rules_; }

 private:
  [[nodiscard]] SteadyStatePoint peak(double caf) const;

  PeakGuardRules rules_;
  // The peak's golden-section search costs ~60 steady states: C_Af changes rarely, so keep the last.
  mutable double cached_caf_ = -1.0;
  mutable SteadyStatePoint cached_peak_;
};

}  // namespace cstr
