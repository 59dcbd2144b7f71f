#pragma once
// IMC-based PID for g(s) = Kp (-beta s + 1) / (tau^2 s^2 + 2 zeta tau s + 1) (paper section 3,
// Bequette table 9.x): with the all-pass factorisation and filter f = 1/(lambda s + 1),
//   Kc = 2 zeta tau / (Kp (beta + lambda)),  tau_I = 2 zeta tau,  tau_D = tau / (2 zeta),
// given here in the parallel form u = Kc e + Ki int(e) + Kd de/dt with Ki = Kc/tau_I, Kd = Kc tau_D.
#include "cstr/linearization.hpp"

namespace cstr {

struct PidGains {
  double kp = 0.0;  // [1/min per mol/L]
  double ki = 0.0;  // [1/min^2 per mol/L]
  double kd = 0.0;  // [per mol/L]
};

struct ImcPidTuning {
  /// Throws ParameterError for lambda <= 0 or a model without a positive gain and tau.
  static PidGains fromModel(const SecondOrderRhpZero& model, double lambda);

  /// The gains printed in section 3 of the paper (lambda = 0.5; Kc as in section 3, not section 7).
  static PidGains paperPrinted();

  /// The gains derived from the corrected model at the paper's operating point.
  static PidGains derivedFromModel(const VanDeVusseParams& p, double lambda);
};

/// The paper's "Ziegler-Nichols" gains (section 6): 0.20 / 0.95 / 0.23.
PidGains paperZieglerNicholsGains();

/// Classic Ziegler-Nichols closed-loop rule from the ultimate gain and period of the D -> C_B
/// transfer function, for comparison with the paper's gains.
struct UltimateCycle {
  double ku = 0.0;
  double pu = 0.0;  // [min]
};
UltimateCycle ultimateCycle(const TransferFunction2& g);
PidGains zieglerNicholsPid(const UltimateCycle& u);

}  // namespace cstr
