#pragma once
// Parallel-form PID, paper eq. 30 written with gains: u = Kp e + Ki int(e) dt + Kd de/dt,
// with saturation, anti-windup, optional first-order derivative filter Kd N s / (s + N), the
// derivative taken on the error (as the paper) or on the measurement (no setpoint kick), and
// setpoint weighting (2-DOF): the proportional term is Kp (b r - y), the integral always acts on
// the full error e = r - y, so b changes how hard a setpoint step kicks, not where the loop settles.
#include "cstr/controller.hpp"
#include "cstr/imc_pid_tuning.hpp"

namespace cstr {

struct PidParameters {
  PidGains gains;
  double derivative_filter_n = 0.0;  // [1/min]; 0 = unfiltered backward difference
  DerivativeOn derivative_on = DerivativeOn::Error;
  AntiWindup anti_windup = AntiWindup::Clamping;
  double tracking_time = 0.0;  // back-calculation time constant [min]; 0 = Kp/Ki (= tau_I)
  InputLimits limits;
  double setpoint_weight = 1.0;  // b in [0, 1]; 1 = the paper's Kp e
  void validate() const;
};

class PidController final : public Controller {
 public:
  explicit PidController(PidParameters params, std::string algorithm = "pid");

  [[nodiscard]] std::string_view algorithm() const noexcept override { return algorithm_; }
  void activate(double u_in_force, double setpoint, const ProcessMeasurement& y) override {
    activateWithOffset(u_in_force, setpoint, y.c_b, 0.0);
  }
  double update(double setpoint, const ProcessMeasurement& y, double dt) override {
    return updateWithOffset(setpoint, y.c_b, dt, 0.0);
  }
  void track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) override {
    trackWithOffset(u_applied, setpoint, y.c_b, dt, 0.0);
  }
  void align(double u_applied) override;
  void reset() override;
  void setParameter(std::string_view key, double value) override;
  [[nodiscard]] std::vector<std::pair<std::string, double>> parameters() const override;
  [[nodiscard]] const InputLimits& limits() const noexcept override { return params_.limits; }

  /// `offset` is added before saturation (the hybrid's switching term), so that anti-windup and
  /// bumpless tracking see the total input, not only the PID's share.
  double updateWithOffset(double setpoint, double measurement, double dt, double offset);
  /// The additive term changed outside update() (a retuned switching gain): the integrator
  /// absorbs the difference so the output stays where it was.
  void replaceOffset(double offset) noexcept {
    integral_ -= offset - last_offset_;
    last_offset_ = offset;
  }
  void activateWithOffset(double u_in_force, double setpoint, double measurement, double offset);
  void trackWithOffset(double u_applied, double setpoint, double measurement, double dt, double offset);

  [[nodiscard]] const PidParameters& pidParameters() const noexcept { return params_; }
  void setPidParameters(const PidParameters& p);  // validated; bumpless
  [[nodiscard]] double integral() const noexcept { return integral_; }

 private:
  double derivativeStep(double error, double measurement, double dt);
  [[nodiscard]] double proportional(double setpoint, double measurement) const noexcept {
    return params_.gains.kp * (params_.setpoint_weight * setpoint - measurement);
  }

  PidParameters params_;
  std::string algorithm_;
  double integral_ = 0.0;
  double derivative_ = 0.0;       // filtered derivative term (already times Kd)
  double previous_signal_ = 0.0;  // e or -y from the previous sample
  double last_setpoint_ = 0.0;
  double last_measurement_ = 0.0;
  double last_output_ = 0.0;
  double last_offset_ = 0.0;
  bool has_previous_ = false;
};

}  // namespace cstr
