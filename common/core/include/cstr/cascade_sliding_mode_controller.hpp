#pragma once
// Cascade sliding-mode controller (algorithm "cascade-smc"), derived in
// docs/sliding-mode-design.md. The paper's surface S = de/dt + c e has relative degree zero in D
// (docs/paper-reproduction.md, section 5); this one is well posed:
//   inner, sliding surface on C_A (eq. SM-1):  sigma = C_A - C_A*,  dsigma/dt = (C_Af - C_A) D - k1 C_A - k3 C_A^2
//     relative degree one in D (dsigma/dt depends on D through C_Af - C_A > 0);
//   equivalent control (eq. SM-3):  D_eq = (k1 C_A + k3 C_A^2) / (C_Af^ - C_A)
//   boundary-layer reaching law (eq. SM-4): D = D_eq - eta / (C_Af^ - C_A) sat(sigma / phi)
//   zero dynamics on sigma = 0 (eq. SM-5): dC_B/dt = -(D_eq + k2) C_B + k1 C_A*, eigenvalue -(D + k2) < 0;
//   outer IMC-PI on C_B (eq. SM-8):  C_A* = Kc (b r - y) + Ki int(e) dt, tuned on the reduced model of
//     eq. SM-7, with setpoint weight b (b = 1: the PI on e; b < 1 softens the reference step).
// Measurements: C_B and C_A (Measurement.c_a); C_Af is not measured, C_Af^ is the model's nominal feed.
#include <string>

#include "cstr/controller.hpp"
#include "cstr/imc_pid_tuning.hpp"
#include "cstr/reactor_model.hpp"

namespace cstr {

/// The reduced model seen by the outer loop when C_A follows C_A* exactly (eq. SM-7):
///   C_B(s) / C_A*(s) = Ko (-beta s + 1) / (tau s + 1).
/// The zero is the plant's own right-half-plane zero (state feedback cannot move zeros).
struct CascadeOuterModel {
  double ko = 0.0;    // [-]
  double beta = 0.0;  // [min]
  double tau = 0.0;   // [min]
};
CascadeOuterModel cascadeOuterModel(const VanDeVusseParams& p, double d, double caf);

/// IMC-PI on the reduced model (eq. SM-8), filter 1/(lambda s + 1), simple factorisation as the
/// repository's IMC-PID: Kc = tau / (Ko (beta + lambda)), Ki = Kc / tau, Kd = 0.
PidGains cascadeOuterGains(const VanDeVusseParams& p, double lambda);

struct CascadeSmcParameters {
  PidGains outer;          // kp [mol/L C_A per mol/L C_B], ki [1/min], kd must be 0
  double eta = 5.0;        // reaching gain [mol/(L min)]: the largest |dsigma/dt| the law commands
  double phi = 0.25;       // boundary-layer width on sigma [mol/L]; phi / eta = inner time constant [min]
  VanDeVusseParams model;  // k1, k2, k3 and C_Af^ = caf_s used by D_eq
  InputLimits limits;
  double setpoint_weight = 1.0;  // b in [0, 1] of the outer proportional term
  void validate() const;
};

class CascadeSlidingModeController final : public Controller {
 public:
  explicit CascadeSlidingModeController(CascadeSmcParameters params, std::string algorithm = "cascade-smc");

  [[nodiscard]] std::string_view algorithm() const noexcept override { return algorithm_; }
  void activate(double u_in_force, double setpoint, const ProcessMeasurement& y) override;
  double update(double setpoint, const ProcessMeasurement& y, double dt) override;
  void track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) override;
  void align(double u_applied) override;
  void reset() override;
  void setParameter(std::string_view key, double value) override;
  [[nodiscard]] std::vector<std::pair<std::string, double>> parameters() const override;
  [[nodiscard]] const InputLimits& limits() const noexcept override { return params_.limits; }

  /// D_eq of eq. SM-3 [1/min] at measured C_A.
  [[nodiscard]] double equivalentControl(double ca) const;
  /// The inner law of eq. SM-4 before the input limits [1/min].
  [[nodiscard]] double innerLaw(double ca, double ca_ref) const;
  [[nodiscard]] double surface() const noexcept { return last_ca_ - last_ca_ref_; }
  [[nodiscard]] double caReference() const noexcept { return last_ca_ref_; }
  [[nodiscard]] const CascadeSmcParameters& cascadeParameters() const noexcept { return params_; }

 private:
  [[nodiscard]] double headroom(double ca) const;
  /// The C_A* for which the inner law at ca gives u (inverse of eq. SM-4 inside the layer; on
  /// its edge when u is further from D_eq than eta allows).
  [[nodiscard]] double referenceFor(double u, double ca) const;
  void backSolve(double u, double setpoint, double cb, double ca);
  [[nodiscard]] double proportional(double setpoint, double cb) const noexcept {
    return params_.outer.kp * (params_.setpoint_weight * setpoint - cb);
  }

  CascadeSmcParameters params_;
  std::string algorithm_;
  double integral_ = 0.0;       // outer integrator, part of C_A* [mol/L]
  double last_setpoint_ = 0.0;  // C_B setpoint [mol/L]
  double last_cb_ = 0.0;        // C_B measurement [mol/L]
  double last_ca_ = 0.0;
  double last_ca_ref_ = 0.0;
  double last_output_ = 0.0;
  bool has_previous_ = false;
};

}  // namespace cstr
