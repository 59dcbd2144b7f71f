#pragma once
// Tunings the core knows to be unstable, or too close to it, refused before they reach a loop.
// Two checks, both on the model linearised at the design point (nominal model, D_s, C_Af_s):
//  - the sliding-mode boundary layer (switching=sat): phi above the sampled-loop bound of
//    hybridSampledBoundaryLayerBound (sliding_mode_analysis.hpp), below it the layer chatters;
//  - the linear part (pid, imc-pid, the PID part of smc/hybrid, the outer PI of cascade-smc):
//    the sampled closed loop stable, with gain and phase margins at least TuningLimits';
//  - cascade-smc's sampled inner law: phi_ca > eta dt / 2 (sigma_(k+1) = (1 - eta dt/phi_ca) sigma_k).
// Pure computation, no state: the services decide what to do with a refusal.
#include <limits>
#include <string>

#include "cstr/controller_factory.hpp"

namespace cstr {

/// Stability and robustness of the sampled linear loop L(z) = C(z) P(z): P the plant with a
/// zero-order hold at dt, C(z) the discrete law exactly as the controller computes it.
struct LoopMargins {
  double spectral_radius = 0.0;  // of the closed loop [-]; < 1 = stable
  // Factor [-] by which the whole law (kp, ki, kd together) may grow before the loop is unstable;
  // +inf when L never crosses the negative real axis.
  double gain_margin = std::numeric_limits<double>::infinity();
  double phase_crossover = std::numeric_limits<double>::quiet_NaN();  // [rad/min]
  // Extra phase lag [deg] the loop tolerates at |L| = 1; +inf when |L| never crosses 1.
  double phase_margin_deg = std::numeric_limits<double>::infinity();
  double gain_crossover = std::numeric_limits<double>::quiet_NaN();  // [rad/min]
};

/// The linear loop of c at sample period dt [min], at the design point: the D -> C_B plant
/// under the config's PID gains, or for cascade-smc the outer PI on its reduced model (eq. SM-7)
/// behind a first-order inner loop of time constant phi_ca / eta [min].
/// derivative_on and setpoint_weight act on the setpoint path only: they do not change L(z).
/// Throws ParameterError for dt <= 0 or an invalid config.
LoopMargins sampledLoopMargins(const ControllerConfig& c, double dt);

/// Minimum robustness of the linear loop. 2 and 30 deg are the textbook floors (6 dB: the gain
/// may double before instability; 30 deg: a damping ratio of about 0.3, i.e. no ringing loop).
struct TuningLimits {
  double min_gain_margin = 2.0;        // [-]
  double min_phase_margin_deg = 30.0;  // [deg]
};

struct TuningVerdict {
  bool ok = true;
  std::string message;  // why it is refused: the parameter, its value and the bound; empty if ok
  explicit operator bool() const noexcept { return ok; }
};

class TuningBounds {
 public:
  explicit TuningBounds(TuningLimits limits = {});

  /// Whether c may run in a loop sampled every dt [min]. Throws ParameterError only for a config
  /// that is invalid in itself (ControllerConfig::validate) or dt <= 0.
  [[nodiscard]] TuningVerdict check(const ControllerConfig& c, double dt) const;

  [[nodiscard]] const TuningLimits& limits() const noexcept { return limits_; }

 private:
  TuningLimits limits_;
};

}  // namespace cstr
