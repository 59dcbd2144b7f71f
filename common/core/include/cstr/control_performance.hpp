#pragma once
// Control performance monitoring of one loop: whether the loop is doing its job, not whether its
// parts are alive. Three conditions, each a level with hysteresis held for a stated model time:
//   loop.saturated    D sits at an actuator limit: the loop has lost its authority;
//   loop.deviation    |r - C_B| stays large after the loop has had its time to settle;
//   loop.oscillating  sustained oscillation by Hägglund's load-disturbance count (T. Hägglund,
//                     "A control-loop performance monitor", Control Eng. Practice 3(11), 1995).
// All timers run on the plant's model time [min], measured in process time constants, so the
// alarm on-delay is here: the supervisor feeds each level to AlarmBook::update with on_delay_s = 0
// (AlarmBook's clock is wall time, which the plant's time_scale decouples from the process).
// Pure: one sample in, one state out; no clock, no logging.
#include <cstddef>
#include <deque>
#include <limits>
#include <string>

namespace cstr {

struct PerformanceRules {
  // Output saturated. The loops settle in 1-3 min, but an ordinary setpoint move down from the
  // yield peak (1.266 -> 1.2) holds D at 0 for 2.1 min (the hybrid, measured live): 5 min (12
  // process time constants of 0.4 min) at a limit is no transient but a loop that has lost authority.
  double saturation_tolerance = 0.005;  // [1/min] |D - limit| within this is at the limit (0.1 % of 0..5)
  double saturation_deadband = 0.005;   // [1/min] leaves the limit only beyond tolerance + this
  double saturation_time_min = 5.0;     // [min] held this long at a limit: saturated
  // Actuator limits when a sample carries none (NaN there); the plant's D range [1/min].
  double u_min = 0.0;
  double u_max = 5.0;

  // Deviation. 0.05 mol/L is about 4 % of C_B = 1.117 and half the smallest setpoint step the
  // operators make; N = 10 time constants (4 min) is well past any normal settling.
  double deviation_limit = 0.05;            // [mol/L] |r - C_B| above this is deviating
  double deviation_clear_fraction = 0.8;    // [-] clears below this fraction of the limit (deadband)
  double process_time_constant_min = 0.4;   // [min] dominant time constant at the design point
  double deviation_time_constants = 10.0;   // [-] N: held N time constants above the limit: deviating
  double settle_allowance_min = 3.0;        // [min] after a setpoint change the deviation timer waits this long
  double setpoint_change_tolerance = 1e-6;  // [mol/L] a larger change of r is a new setpoint

  // Sustained oscillation (Hägglund). Between two zero crossings of e = r - C_B the monitor
  // integrates |e|; IAE > IAE_lim = 2 a / w_u = a T_u / pi is one load disturbance, i.e. what a
  // sine of amplitude a and the loop's ultimate period T_u leaves in half a period. A cycle of
  // amplitude A and period T counts every half period when A T > a T_u. T_u = 0.15 min, a = 0.01
  // mol/L catch a 0.02 mol/L cycle of any period from 0.1 min up (the observed hybrid limit cycles
  // are 0.4-0.5 min), while white noise of sigma 0.002 mol/L at 0.01 min never integrates that far.
  double oscillation_amplitude = 0.01;  // [mol/L] a: also the peak |e| a half period needs to count
  double ultimate_period_min = 0.15;    // [min] T_u: the shortest period the monitor must catch
  double crossing_band = 0.005;         // [mol/L] e changes sign only beyond +-this (noise is no crossing)
  // Hägglund's T_sup = 50 T_u and n_lim = 10: more than 10 load disturbances in 7.5 min are no
  // disturbances but an oscillation; a well-damped step gives 1-3 of them. A 1 min period still
  // gives 15 in the window.
  double supervision_window_min = 7.5;  // [min] T_sup: the sliding window of the count
  int detection_limit = 10;             // n_lim: oscillating when the count exceeds it, clear below it

  /// Throws ParameterError naming the field, its value and the allowed range.
  void validate() const;
  /// IAE_lim = a T_u / pi [mol min/L].
  [[nodiscard]] double iaeLimit() const;
};

/// One plant measurement as the supervisor receives it.
struct PerformanceSample {
  double model_time_min = 0.0;  // the plant's model time [min]; going back means the plant restarted
  double setpoint = 0.0;        // r in force [mol/L]
  double c_b = 0.0;             // measured C_B [mol/L]
  double u_applied = 0.0;       // D the plant applies [1/min]
  double u_min = std::numeric_limits<double>::quiet_NaN();  // actuator limits [1/min]; NaN: PerformanceRules'
  double u_max = std::numeric_limits<double>::quiet_NaN();
  bool applying = true;  // the plant applies commands (normal mode); false in fail-safe or starting
};

enum class SaturationSide { None, Low, High };
const char* toString(SaturationSide s) noexcept;  // "none", "low", "high"

/// The three levels after one sample, with the operator's text for each one that is raised.
struct PerformanceState {
  bool evaluated = false;  // false: the sample was skipped (plant not applying commands), all clear

  bool saturated = false;
  SaturationSide saturation_side = SaturationSide::None;  // the limit D is at (also before it is saturated)
  double saturated_for_min = 0.0;                         // [min] model time at that limit
  std::string saturated_text;

  bool deviating = false;
  double deviation = 0.0;          // r - C_B [mol/L]
  double deviating_for_min = 0.0;  // [min] model time above the limit (timer of this episode)
  std::string deviation_text;

  bool oscillating = false;
  int load_disturbances = 0;  // detections in the supervision window (at most detection_limit + 1)
  std::string oscillation_text;
};

class ControlPerformanceMonitor {
 public:
  /// Validates the rules (ParameterError).
  explicit ControlPerformanceMonitor(PerformanceRules rules = {});

  /// Evaluates one sample. Samples while the plant does not apply commands are skipped and clear
  /// everything (the plant's own fail-safe alarm covers them; each episode is reported once);
  /// model time going backwards (a plant restart) starts afresh from that sample.
  PerformanceState update(const PerformanceSample& s);

  /// Forget all history (timers, oscillation count).
  void reset();

  [[nodiscard]] const PerformanceRules& rules() const noexcept { return rules_; }

 private:
  void updateSaturation(const PerformanceSample& s, PerformanceState& out);
  void updateDeviation(const PerformanceSample& s, PerformanceState& out);
  void updateOscillation(const PerformanceSample& s, double dt, PerformanceState& out);

  PerformanceRules rules_;
  bool started_ = false;
  double last_time_ = 0.0;
  double last_setpoint_ = 0.0;

  SaturationSide side_ = SaturationSide::None;
  double at_limit_since_ = 0.0;
  bool saturated_ = false;

  double settle_until_ = 0.0;  // model time the deviation timer waits for after a setpoint change
  bool above_ = false;         // |e| above the limit, held through the deadband
  double above_since_ = 0.0;
  bool deviating_ = false;

  int sign_ = 0;  // sign of e outside the crossing band (0: not yet known)
  double iae_ = 0.0;
  double peak_ = 0.0;
  std::deque<double> detections_;  // model times of the newest load disturbances
  bool oscillating_ = false;
};

}  // namespace cstr
