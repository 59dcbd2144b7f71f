#include "cstr/pid_controller.hpp"

#include <cmath>
#include <string>

#include "cstr/validation.hpp"

namespace cstr {

double requireMeasuredCa(const ProcessMeasurement& y, std::string_view algorithm) {
  if (!std::isfinite(y.c_a))
    throw ParameterError(
        formatRangeError("C_A measurement", y.c_a, "a finite number (" + std::string(algorithm) + " needs C_A)"));
  return y.c_a;
}

void InputLimits::validate() const {
  if (std::isnan(u_min) || std::isnan(u_max) || !(u_max > u_min))
    throw ParameterError(formatRangeError("u_max", u_max, "> u_min = " + std::to_string(u_min)));
}

void PidParameters::validate() const {
  requireNonNegative("kp", gains.kp);
  requireNonNegative("ki", gains.ki);
  requireNonNegative("kd", gains.kd);
  requireNonNegative("n (derivative filter)", derivative_filter_n);
  requireNonNegative("tracking_time", tracking_time);
  requireInRange("setpoint_weight", setpoint_weight, 0.0, 1.0);
  if (anti_windup == AntiWindup::BackCalculation && tracking_time == 0.0 && gains.ki == 0.0)
    throw ParameterError("anti_windup = back-calculation needs ki > 0 or tracking_time > 0");
  limits.validate();
}

PidController::PidController(PidParameters params, std::string algorithm)
    : params_(params), algorithm_(std::move(algorithm)) {
  params_.validate();
}

void PidController::reset() {
  integral_ = derivative_ = previous_signal_ = last_output_ = last_offset_ = 0.0;
  last_setpoint_ = last_measurement_ = 0.0;
  has_previous_ = false;
}

void PidController::activateWithOffset(double u_in_force, double setpoint, double measurement, double offset) {
  const double e = setpoint - measurement;
  previous_signal_ = params_.derivative_on == DerivativeOn::Error ? e : -measurement;
  derivative_ = 0.0;
  integral_ = u_in_force - proportional(setpoint, measurement) - offset;
  last_setpoint_ = setpoint;
  last_measurement_ = measurement;
  last_output_ = u_in_force;
  last_offset_ = offset;
  has_previous_ = true;
}

double PidController::derivativeStep(double error, double measurement, double dt) {
  const double signal = params_.derivative_on == DerivativeOn::Error ? error : -measurement;
  if (!has_previous_) previous_signal_ = signal;
  const double delta = signal - previous_signal_;
  previous_signal_ = signal;
  const double n = params_.derivative_filter_n;
  // Backward-Euler discretisation of Kd N s / (s + N); N = 0 means the plain difference quotient.
  derivative_ = n > 0.0 ? (derivative_ + params_.gains.kd * n * delta) / (1.0 + n * dt) : params_.gains.kd * delta / dt;
  return derivative_;
}

double PidController::updateWithOffset(double setpoint, double measurement, double dt, double offset) {
  requirePositive("dt", dt);
  const double e = setpoint - measurement;
  const double d = derivativeStep(e, measurement, dt);
  const double p = proportional(setpoint, measurement);
  const double step = params_.gains.ki * e * dt;
  double u_unsat = 0.0;
  double u = 0.0;
  switch (params_.anti_windup) {
    case AntiWindup::None:
      integral_ += step;
      u_unsat = p + integral_ + d + offset;
      u = params_.limits.clamp(u_unsat);
      break;
    case AntiWindup::Clamping: {
      // Conditional integration: stop integrating while saturated and the error pushes further out.
      const double candidate = integral_ + step;
      u_unsat = p + candidate + d + offset;
      u = params_.limits.clamp(u_unsat);
      const bool pushes_out = (u_unsat > u && e > 0.0) || (u_unsat < u && e < 0.0);
      if (!pushes_out) {
        integral_ = candidate;
      } else {
        u_unsat = p + integral_ + d + offset;
        u = params_.limits.clamp(u_unsat);
      }
      break;
    }
    case AntiWindup::BackCalculation: {
      const double tt = params_.tracking_time > 0.0 ? params_.tracking_time : params_.gains.kp / params_.gains.ki;
      u_unsat = p + integral_ + d + offset;
      u = params_.limits.clamp(u_unsat);
      integral_ += step + (u - u_unsat) * dt / tt;
      break;
    }
  }
  has_previous_ = true;
  last_setpoint_ = setpoint;
  last_measurement_ = measurement;
  last_output_ = u;
  last_offset_ = offset;
  return u;
}

void PidController::trackWithOffset(double u_applied, double setpoint, double measurement, double dt, double offset) {
  requirePositive("dt", dt);
  const double e = setpoint - measurement;
  const double d = derivativeStep(e, measurement, dt);
  // Back-solve the integrator so that this controller's output equals the applied input.
  integral_ = u_applied - proportional(setpoint, measurement) - d - offset;
  has_previous_ = true;
  last_setpoint_ = setpoint;
  last_measurement_ = measurement;
  last_output_ = u_applied;
  last_offset_ = offset;
}

void PidController::align(double u_applied) {
  if (!has_previous_) return;
  integral_ += u_applied - last_output_;
  last_output_ = u_applied;
}

void PidController::setPidParameters(const PidParameters& p) {
  p.validate();
  // Keep the last output continuous under the new gains (bumpless retune).
  const double scale = params_.gains.kd > 0.0 ? p.gains.kd / params_.gains.kd : 0.0;
  derivative_ *= scale;
  params_ = p;
  if (has_previous_)
    integral_ = last_output_ - proportional(last_setpoint_, last_measurement_) - derivative_ - last_offset_;
}

void PidController::setParameter(std::string_view key, double value) {
  PidParameters p = params_;
  if (key == "kp") p.gains.kp = value;
  else if (key == "ki") p.gains.ki = value;
  else if (key == "kd") p.gains.kd = value;
  else if (key == "n") p.derivative_filter_n = value;
  else if (key == "tracking_time") p.tracking_time = value;
  else if (key == "setpoint_weight") p.setpoint_weight = value;
  else if (key == "u_min") p.limits.u_min = value;
  else if (key == "u_max") p.limits.u_max = value;
  else
    throw ParameterError("unknown parameter '" + std::string(key) + "' for " + algorithm_ +
                         "; allowed: kp, ki, kd, n, tracking_time, setpoint_weight, u_min, u_max");
  requireFinite(key, value);
  setPidParameters(p);
}

std::vector<std::pair<std::string, double>> PidController::parameters() const {
  return {{"kp", params_.gains.kp},
          {"ki", params_.gains.ki},
          {"kd", params_.gains.kd},
          {"n", params_.derivative_filter_n},
          {"tracking_time", params_.tracking_time},
          {"setpoint_weight", params_.setpoint_weight},
          // Declared so that an audit re-executes the same law; set at start only (--set derivative_on=).
          {"derivative_on_measurement", params_.derivative_on == DerivativeOn::Measurement ? 1.0 : 0.0},
          {"u_min", params_.limits.u_min},
          {"u_max", params_.limits.u_max}};
}

}  // namespace cstr
