#pragma once
// The one interface every control algorithm implements. The lifecycle is the one a supervisor
// needs for hot swap: a standby instance is activated with the input in force (bumpless start),
// tracks the applied input while it is not in charge, and is updated once per sample while it is.
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace cstr {

/// Input limits in the controller's own units (absolute D in 1/min on the plant, deviation
/// D - D_s in the linear study).
struct InputLimits {
  double u_min = 0.0;  // the dilution rate cannot be negative
  double u_max = std::numeric_limits<double>::infinity();
  void validate() const;
  [[nodiscard]] double clamp(double u) const { return u < u_min ? u_min : (u > u_max ? u_max : u); }
  static InputLimits unbounded() {
    return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  }
};

/// What a controller reads from one measurement sample [mol/L]. C_B is the controlled output and
/// all that the output-feedback laws (pid, imc-pid, smc, hybrid) use; C_A is the plant's second
/// measurement, which a state-based surface needs (cascade-smc, docs/sliding-mode-design.md).
/// NaN = not measured: a law that needs it refuses the sample.
struct ProcessMeasurement {
  double c_b = 0.0;
  double c_a = std::numeric_limits<double>::quiet_NaN();
  // Implicit on purpose: a C_B value alone is a complete sample for the output-feedback laws.
  ProcessMeasurement(double cb) : c_b(cb) {}  // NOLINT(google-explicit-constructor)
  ProcessMeasurement(double cb, double ca) : c_b(cb), c_a(ca) {}
};

/// The measured C_A of a state-based law (cascade-smc, mpc); throws ParameterError naming the
/// measurement and the law when it is not finite.
double requireMeasuredCa(const ProcessMeasurement& y, std::string_view algorithm);

enum class DerivativeOn { Error, Measurement };
enum class AntiWindup { None, Clamping, BackCalculation };

/// The most points a forecast holds (Controller::forecast): mpc's longest horizon, and the bound
/// of ControllerStatus.forecast_c_b in idl/ControllerStatus.idl.
inline constexpr std::size_t kMaxForecastPoints = 60;

class Controller {
 public:
  virtual ~Controller() = default;
  Controller() = default;
  Controller(const Controller&) = default;
  Controller& operator=(const Controller&) = default;
  Controller(Controller&&) = default;
  Controller& operator=(Controller&&) = default;

  [[nodiscard]] virtual std::string_view algorithm() const noexcept = 0;

  /// Take charge with u_in_force applied: the next update() moves u only by the control law's
  /// own step, never by a jump from a stale internal state.
  virtual void activate(double u_in_force, double setpoint, const ProcessMeasurement& y) = 0;

  /// One control period: returns the input to apply, already within limits. dt in minutes.
  virtual double update(double setpoint, const ProcessMeasurement& y, double dt) = 0;

  /// Standby: follow the input someone else applied so that a later take-over is bumpless.
  virtual void track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) = 0;

  /// The input actually applied after this controller's last update() was u_applied (another
  /// controller was in charge, the plant saturated it or held a fail-safe value): shift the
  /// internal state so that the next update() continues from u_applied, as if it had produced it.
  virtual void align(double u_applied) = 0;

  /// Forget all history (integrators, filters, previous samples).
  virtual void reset() = 0;

  /// Change one parameter live (validated first; on error nothing changes). The output stays
  /// continuous: integrator state absorbs the change of gains.
  virtual void setParameter(std::string_view key, double value) = 0;

  /// Current parameters as (name, value) pairs, for status reports and audits.
  [[nodiscard]] virtual std::vector<std::pair<std::string, double>> parameters() const = 0;

  [[nodiscard]] virtual const InputLimits& limits() const noexcept = 0;

  /// The C_B the law aims at in place of the setpoint [mol/L] while in charge (mpc's economic
  /// mode: the most product left of the peak); nullopt when it regulates to the setpoint in force.
  /// The supervisor judges the loop's deviation against it (LoopSupervisor).
  [[nodiscard]] virtual std::optional<double> economicTarget() const noexcept { return std::nullopt; }

  /// What the law predicts C_B will do under its own plan: c_b[j] [mol/L] at (j + 1) step [min]
  /// after the sample it last answered. Empty (no values) for the laws that do not predict; valid
  /// until the next call of update(), activate() or reset().
  struct Forecast {
    double step = 0.0;
    std::span<const double> c_b;  // at most kMaxForecastPoints
  };
  [[nodiscard]] virtual Forecast forecast() const noexcept { return {}; }
};

/// Whether a controller in a sampled loop should align() on the input the plant reports: yes
/// when another controller supplied it or the plant holds it (fail-safe), so that taking over
/// and resuming continue from it. No when the plant applies our own answers: that input is our
/// answer of 1 + d samples ago (d the network's delay), and re-basing on it every sample feeds
/// the delay back into the integral; the input then chatters (docs/reliability.md, "Delay").
[[nodiscard]] constexpr bool tracksAppliedInput(bool applied_is_ours, bool plant_applies_commands) noexcept {
  return !applied_is_ours || !plant_applies_commands;
}

}  // namespace cstr
