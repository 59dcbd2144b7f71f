#include "cstr/sliding_mode_controller.hpp"

#include <string>

#include "cstr/validation.hpp"

namespace cstr {

SlidingModeController::SlidingModeController(PidParameters continuous, SlidingModeParameters smc, std::string algorithm)
    : continuous_(continuous, std::move(algorithm)),
      smc_(smc),
      surface_(smc.c, smc.derivative_filter_n, continuous.derivative_on) {
  smc_.validate();
}

void SlidingModeController::activate(double u_in_force, double setpoint, const ProcessMeasurement& y) {
  const double measurement = y.c_b;
  const double e = setpoint - measurement;
  surface_.reset(e, measurement);
  // The switching term already in force at take-over is part of u_in_force, not a new step.
  last_switching_ = switchingTerm(smc_, surface_.value());
  continuous_.activateWithOffset(u_in_force, setpoint, measurement, last_switching_);
}

double SlidingModeController::update(double setpoint, const ProcessMeasurement& y, double dt) {
  const double measurement = y.c_b;
  const double s = surface_.update(setpoint - measurement, dt, measurement);
  last_switching_ = switchingTerm(smc_, s);
  return continuous_.updateWithOffset(setpoint, measurement, dt, last_switching_);
}

void SlidingModeController::track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) {
  const double measurement = y.c_b;
  const double s = surface_.update(setpoint - measurement, dt, measurement);
  last_switching_ = switchingTerm(smc_, s);
  continuous_.trackWithOffset(u_applied, setpoint, measurement, dt, last_switching_);
}

void SlidingModeController::reset() {
  continuous_.reset();
  surface_ = SlidingSurface(smc_.c, smc_.derivative_filter_n, continuous_.pidParameters().derivative_on);
  last_switching_ = 0.0;
}

void SlidingModeController::setParameter(std::string_view key, double value) {
  if (key == "c" || key == "k" || key == "phi" || key == "surface_n") {
    requireFinite(key, value);
    SlidingModeParameters p = smc_;
    if (key == "c") p.c = value;
    else if (key == "k") p.k = value;
    else if (key == "phi") p.phi = value;
    else p.derivative_filter_n = value;
    p.validate();
    smc_ = p;
    surface_.setSlope(p.c);
    surface_.setFilter(p.derivative_filter_n);
    // Bumpless retune: the PID integrator absorbs the change of the switching term.
    last_switching_ = switchingTerm(smc_, surface_.value());
    continuous_.replaceOffset(last_switching_);
    return;
  }
  if (key == "boundary_layer") {
    requireInRange(key, value, 0.0, 1.0);
    smc_.switching = value != 0.0 ? SwitchingFunction::BoundaryLayer : SwitchingFunction::Sign;
    return;
  }
  try {
    continuous_.setParameter(key, value);
  } catch (const ParameterError& e) {
    const std::string msg = e.what();
    if (msg.rfind("unknown parameter", 0) == 0) throw ParameterError(msg + ", c, k, phi, surface_n, boundary_layer");
    throw;
  }
}

std::vector<std::pair<std::string, double>> SlidingModeController::parameters() const {
  auto out = continuous_.parameters();
  out.emplace_back("c", smc_.c);
  out.emplace_back("k", smc_.k);
  out.emplace_back("phi", smc_.phi);
  out.emplace_back("boundary_layer", smc_.switching == SwitchingFunction::BoundaryLayer ? 1.0 : 0.0);
  return out;
}

}  // namespace cstr
