#pragma once
// Isothermal Van de Vusse CSTR (A -> B -> C, 2A -> D), paper eq. 11-12 as corrected in
// docs/paper-reproduction.md:
//   dC_A/dt = D (C_Af - C_A) - k1 C_A - k3 C_A^2
//   dC_B/dt = -D C_B + k1 C_A - k2 C_B
// Time in minutes, concentrations in mol/L, D = F/V in 1/min.
#include <array>
#include <vector>

namespace cstr {

struct VanDeVusseParams {
  double k1 = 5.0 / 6.0;   // [1/min]
  double k2 = 5.0 / 3.0;   // [1/min]
  double k3 = 1.0 / 6.0;   // [L/(mol min)]  (the paper prints 1/min)
  double caf_s = 10.0;     // nominal feed concentration of A [mol/L] (never stated in the paper)
  double d_s = 4.0 / 7.0;  // nominal dilution rate [1/min] (paper: 0.5714)

  /// Throws std::invalid_argument naming the field if any value is not physical.
  void validate() const;
};

struct ReactorState {
  double ca = 0.0;  // [mol/L]
  double cb = 0.0;  // [mol/L]
};

/// Right-hand side of eq. 11-12 for dilution rate d [1/min] and feed concentration caf [mol/L].
ReactorState reactorDerivatives(const VanDeVusseParams& p, const ReactorState& x, double d, double caf);

/// Jacobian d(f)/d(x) of eq. 11-12, row-major [[dfA/dCA, dfA/dCB], [dfB/dCA, dfB/dCB]].
std::array<double, 4> reactorJacobian(const VanDeVusseParams& p, const ReactorState& x, double d);

/// Unique non-negative steady state for d >= 0, caf >= 0 (the positive root of the quadratic).
ReactorState steadyState(const VanDeVusseParams& p, double d, double caf);

struct SteadyStatePoint {
  double d = 0.0;
  double cb = 0.0;
};

/// C_B(D) at the steady state on a uniform grid of n points over [d_lo, d_hi].
std::vector<SteadyStatePoint> steadyStateCurve(const VanDeVusseParams& p, double caf, double d_lo, double d_hi, int n);

/// The maximum of C_B(D) over D >= 0 for a given caf: the top of the reachable set [0, cb].
SteadyStatePoint maximumProduct(const VanDeVusseParams& p, double caf);

/// The reachable steady-state C_B for caf and inputs in [d_min, d_max]: [cb_lo, cb_hi].
struct ReachableSet {
  double cb_lo = 0.0;
  double cb_hi = 0.0;
  double d_at_max = 0.0;
  [[nodiscard]] bool contains(double cb) const { return cb >= cb_lo && cb <= cb_hi; }
};
ReachableSet reachableSet(const VanDeVusseParams& p, double caf, double d_min, double d_max);

/// The dilution rates that hold C_B = cb at steady state (0, 1 or 2 of them, ascending).
std::vector<double> inputsForSetpoint(const VanDeVusseParams& p, double caf, double cb);

}  // namespace cstr
