#include "cstr/cascade_sliding_mode_controller.hpp"

#include <algorithm>
#include <cmath>

#include "cstr/validation.hpp"

namespace cstr {

CascadeOuterModel cascadeOuterModel(const VanDeVusseParams& p, double d, double caf) {
  const ReactorState x = steadyState(p, d, caf);
  const auto a = reactorJacobian(p, x, d);  // [[a11, 0], [a21, a22]]
  const double b1 = caf - x.ca;             // dF_A/dD
  const double b2 = -x.cb;                  // dF_B/dD
  // Eq. SM-6: with C_A = C_A*, D = D_eq(C_A*), so dD/dC_A* = -a11 / b1 (static part) and
  // C_B(s) = (a21 + b2 (s - a11) / b1) / (s - a22) C_A*(s).
  const double n0 = a[2] - b2 * a[0] / b1;
  if (!(n0 > 0.0))
    throw ParameterError(formatRangeError("cascade outer gain", n0, "> 0 (operating point left of the C_B peak)"));
  return {n0 / -a[3], (-b2 / b1) / n0, 1.0 / -a[3]};
}

PidGains cascadeOuterGains(const VanDeVusseParams& p, double lambda) {
  requirePositive("lambda", lambda);
  const CascadeOuterModel m = cascadeOuterModel(p, p.d_s, p.caf_s);
  const double kc = m.tau / (m.ko * (m.beta + lambda));
  return {kc, kc / m.tau, 0.0};
}

void CascadeSmcParameters::validate() const {
  requireNonNegative("kp", outer.kp);
  requireNonNegative("ki", outer.ki);
  requireInRange("setpoint_weight", setpoint_weight, 0.0, 1.0);
  if (outer.kd != 0.0) throw ParameterError(formatRangeError("kd", outer.kd, "0 (cascade-smc has no derivative term)"));
  requirePositive("eta", eta);
  requirePositive("phi_ca", phi);
  model.validate();
  limits.validate();
}

CascadeSlidingModeController::CascadeSlidingModeController(CascadeSmcParameters params, std::string algorithm)
    : params_(params), algorithm_(std::move(algorithm)) {
  params_.validate();
}

double CascadeSlidingModeController::headroom(double ca) const {
  // C_Af^ - C_A > 0 on every physical state (C_A < C_Af); the floor only keeps an absurd
  // measurement from dividing by zero, the input limits do the rest.
  return std::max(params_.model.caf_s - ca, 0.01 * params_.model.caf_s);
}

double CascadeSlidingModeController::equivalentControl(double ca) const {
  const auto& m = params_.model;
  return (m.k1 * ca + m.k3 * ca * ca) / headroom(ca);  // eq. SM-3 with dC_A*/dt = 0
}

double CascadeSlidingModeController::innerLaw(double ca, double ca_ref) const {
  const double r = (ca - ca_ref) / params_.phi;
  const double sat = r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r);
  return equivalentControl(ca) - params_.eta / headroom(ca) * sat;  // eq. SM-4
}

double CascadeSlidingModeController::referenceFor(double u, double ca) const {
  const double r = std::clamp((equivalentControl(ca) - u) * headroom(ca) / params_.eta, -1.0, 1.0);
  return ca - params_.phi * r;
}

void CascadeSlidingModeController::backSolve(double u, double setpoint, double cb, double ca) {
  last_ca_ref_ = referenceFor(u, ca);
  integral_ = last_ca_ref_ - proportional(setpoint, cb);
  last_setpoint_ = setpoint;
  last_cb_ = cb;
  last_ca_ = ca;
  last_output_ = u;
  has_previous_ = true;
}

void CascadeSlidingModeController::activate(double u_in_force, double setpoint, const ProcessMeasurement& y) {
  backSolve(u_in_force, setpoint, y.c_b, requireMeasuredCa(y, algorithm_));
}

void CascadeSlidingModeController::track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) {
  requirePositive("dt", dt);
  backSolve(u_applied, setpoint, y.c_b, requireMeasuredCa(y, algorithm_));
}

double CascadeSlidingModeController::update(double setpoint, const ProcessMeasurement& y, double dt) {
  requirePositive("dt", dt);
  const double ca = requireMeasuredCa(y, algorithm_);
  const double e = setpoint - y.c_b;
  if (!has_previous_) backSolve(equivalentControl(ca), setpoint, y.c_b, ca);  // never activated: start on the surface
  const auto& g = params_.outer;
  const double candidate = integral_ + g.ki * e * dt;
  const double p = proportional(setpoint, y.c_b);
  double ca_ref = p + candidate;
  double u_unsat = innerLaw(ca, ca_ref);
  double u = params_.limits.clamp(u_unsat);
  // Conditional integration as the PID's clamping: a larger e raises C_A* and so D (eq. SM-4),
  // so stop integrating while D is at a limit and e pushes further out.
  const bool pushes_out = (u_unsat > u && e > 0.0) || (u_unsat < u && e < 0.0);
  if (!pushes_out) {
    integral_ = candidate;
  } else {
    ca_ref = p + integral_;
    u = params_.limits.clamp(innerLaw(ca, ca_ref));
  }
  last_setpoint_ = setpoint;
  last_cb_ = y.c_b;
  last_ca_ = ca;
  last_ca_ref_ = ca_ref;
  last_output_ = u;
  return u;
}

void CascadeSlidingModeController::align(double u_applied) {
  if (!has_previous_) return;
  // Move C_A* (through the integrator) to where the inner law gives u_applied at the last C_A.
  const double ref = referenceFor(u_applied, last_ca_);
  integral_ += ref - last_ca_ref_;
  last_ca_ref_ = ref;
  last_output_ = u_applied;
}

void CascadeSlidingModeController::reset() {
  integral_ = last_setpoint_ = last_cb_ = last_ca_ = last_ca_ref_ = last_output_ = 0.0;
  has_previous_ = false;
}

void CascadeSlidingModeController::setParameter(std::string_view key, double value) {
  requireFinite(key, value);
  CascadeSmcParameters p = params_;
  if (key == "kp") p.outer.kp = value;
  else if (key == "ki") p.outer.ki = value;
  else if (key == "kd") p.outer.kd = value;
  else if (key == "eta") p.eta = value;
  else if (key == "phi_ca") p.phi = value;
  else if (key == "setpoint_weight") p.setpoint_weight = value;
  else if (key == "u_min") p.limits.u_min = value;
  else if (key == "u_max") p.limits.u_max = value;
  else
    throw ParameterError("unknown parameter '" + std::string(key) + "' for " + algorithm_ +
                         "; allowed: kp, ki, eta, phi_ca, setpoint_weight, u_min, u_max");
  p.validate();
  params_ = p;
  // Bumpless retune: C_A* is re-solved so that the new law gives the last output at the last C_A.
  if (has_previous_) backSolve(last_output_, last_setpoint_, last_cb_, last_ca_);
}

std::vector<std::pair<std::string, double>> CascadeSlidingModeController::parameters() const {
  return {{"kp", params_.outer.kp},        {"ki", params_.outer.ki},
          {"kd", params_.outer.kd},        {"eta", params_.eta},
          {"phi_ca", params_.phi},         {"setpoint_weight", params_.setpoint_weight},
          {"u_min", params_.limits.u_min}, {"u_max", params_.limits.u_max}};
}

}  // namespace cstr
