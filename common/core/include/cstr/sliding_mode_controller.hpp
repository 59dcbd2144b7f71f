#pragma once
// U = U_C + U_D (paper eq. 25): a continuous PID part plus the discontinuous switching term on
// the sliding surface. The paper's hybrid is this with the IMC-PID as U_C (section 7); our
// stand-alone SMC uses an equivalent control that integrates the surface,
// U_C = ks int(S) dt = ks (e + c int(e) dt), i.e. a PI with Kp = ks, Ki = ks c (the paper gives no
// U_C for pure SMC; see docs/paper-reproduction.md). The hybrid composes the PID, it does not copy it.
#include "cstr/pid_controller.hpp"
#include "cstr/sliding_surface.hpp"

namespace cstr {

class SlidingModeController final : public Controller {
 public:
  SlidingModeController(PidParameters continuous, SlidingModeParameters smc, std::string algorithm);

  [[nodiscard]] std::string_view algorithm() const noexcept override { return continuous_.algorithm(); }
  void activate(double u_in_force, double setpoint, const ProcessMeasurement& y) override;
  double update(double setpoint, const ProcessMeasurement& y, double dt) override;
  void track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) override;
  void align(double u_applied) override { continuous_.align(u_applied); }
  void reset() override;
  void setParameter(std::string_view key, double value) override;
  [[nodiscard]] std::vector<std::pair<std::string, double>> parameters() const override;
  [[nodiscard]] const InputLimits& limits() const noexcept override { return continuous_.limits(); }

  [[nodiscard]] double surface() const noexcept { return surface_.value(); }
  [[nodiscard]] double lastSwitchingTerm() const noexcept { return last_switching_; }

 private:
  PidController continuous_;
  SlidingModeParameters smc_;
  SlidingSurface surface_;
  double last_switching_ = 0.0;
};

}  // namespace cstr
