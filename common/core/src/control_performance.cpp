#include "cstr/control_performance.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "cstr/number_text.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

std::string num(double v) { return significant(v, 3); }

}  // namespace

void PerformanceRules::validate() const {
  requirePositive("saturation_tolerance", saturation_tolerance);
  requireNonNegative("saturation_deadband", saturation_deadband);
  requirePositive("saturation_time_min", saturation_time_min);
  if (std::isnan(u_min) || std::isnan(u_max) || !(u_min < u_max)) {
    throw ParameterError(formatRangeError("u_min", u_min, "a number below u_max = " + significant(u_max)));
  }
  requirePositive("deviation_limit", deviation_limit);
  requireInRange("deviation_clear_fraction", deviation_clear_fraction, 0.0, 1.0);
  requirePositive("process_time_constant_min", process_time_constant_min);
  requirePositive("deviation_time_constants", deviation_time_constants);
  requireNonNegative("settle_allowance_min", settle_allowance_min);
  requireNonNegative("setpoint_change_tolerance", setpoint_change_tolerance);
  requirePositive("oscillation_amplitude", oscillation_amplitude);
  requirePositive("ultimate_period_min", ultimate_period_min);
  // A band as wide as the amplitude would hide the very half periods that must count.
  if (!(crossing_band >= 0.0 && crossing_band < oscillation_amplitude)) {
    throw ParameterError(formatRangeError("crossing_band", crossing_band,
                                          "[0, oscillation_amplitude = " + significant(oscillation_amplitude) + ")"));
  }
  requireInRange("detection_limit", detection_limit, 1, 10000);
  // More than n_lim half periods of T_u must fit in the window, or no oscillation can ever count.
  const double shortest = 0.5 * ultimate_period_min * (detection_limit + 1);
  if (!(std::isfinite(supervision_window_min) && supervision_window_min > shortest)) {
    throw ParameterError(
        formatRangeError("supervision_window_min", supervision_window_min,
                         "finite and > (detection_limit + 1) * ultimate_period_min / 2 = " + significant(shortest)));
  }
}

double PerformanceRules::iaeLimit() const { return oscillation_amplitude * ultimate_period_min / std::numbers::pi; }

const char* toString(SaturationSide s) noexcept {
  switch (s) {
    case SaturationSide::None: return "none";
    case SaturationSide::Low: return "low";
    case SaturationSide::High: return "high";
  }
  return "unknown";
}

ControlPerformanceMonitor::ControlPerformanceMonitor(PerformanceRules rules) : rules_(rules) { rules_.validate(); }

void ControlPerformanceMonitor::reset() {
  started_ = false;
  side_ = SaturationSide::None;
  saturated_ = false;
  above_ = false;
  deviating_ = false;
  sign_ = 0;
  iae_ = peak_ = 0.0;
  detections_.clear();
  oscillating_ = false;
}

PerformanceState ControlPerformanceMonitor::update(const PerformanceSample& s) {
  PerformanceState out;
  // Fail-safe or starting: the plant's own alarm tells; timers start afresh once it applies again.
  if (!s.applying || !std::isfinite(s.model_time_min)) {
    reset();
    return out;
  }
  if (started_ && s.model_time_min < last_time_) reset();  // the plant restarted its model time
  double dt = 0.0;
  if (!started_) {
    started_ = true;
    last_setpoint_ = s.setpoint;
    settle_until_ = s.model_time_min + rules_.settle_allowance_min;  // a (re)start settles like a step
  } else {
    dt = s.model_time_min - last_time_;
  }
  last_time_ = s.model_time_min;
  out.evaluated = true;
  updateSaturation(s, out);
  updateDeviation(s, out);
  updateOscillation(s, dt, out);
  return out;
}

void ControlPerformanceMonitor::updateSaturation(const PerformanceSample& s, PerformanceState& out) {
  const double lo = std::isnan(s.u_min) ? rules_.u_min : s.u_min;
  const double hi = std::isnan(s.u_max) ? rules_.u_max : s.u_max;
  const double d = s.u_applied;
  const double leave = rules_.saturation_tolerance + rules_.saturation_deadband;
  // Held at a limit through the deadband; entered within the tolerance. An infinite limit is never reached.
  SaturationSide side = SaturationSide::None;
  if (side_ == SaturationSide::High && d >= hi - leave) side = SaturationSide::High;
  else if (side_ == SaturationSide::Low && d <= lo + leave) side = SaturationSide::Low;
  else if (d >= hi - rules_.saturation_tolerance) side = SaturationSide::High;
  else if (d <= lo + rules_.saturation_tolerance) side = SaturationSide::Low;
  if (side != side_) {
    side_ = side;
    at_limit_since_ = s.model_time_min;
    saturated_ = false;
  }
  if (side_ == SaturationSide::None) return;
  const double held = s.model_time_min - at_limit_since_;
  if (held > rules_.saturation_time_min) saturated_ = true;
  out.saturation_side = side_;
  out.saturated_for_min = held;
  out.saturated = saturated_;
  if (!saturated_) return;
  const bool high = side_ == SaturationSide::High;
  out.saturated_text = "D = " + num(d) + " 1/min at its " + (high ? "upper" : "lower") + " limit " +
                       num(high ? hi : lo) + " 1/min for " + num(held) + " min (alarm after " +
                       num(rules_.saturation_time_min) + " min): the loop cannot act further";
}

void ControlPerformanceMonitor::updateDeviation(const PerformanceSample& s, PerformanceState& out) {
  const double t = s.model_time_min;
  // A new setpoint is a step, not a deviation, until it has had its time to settle.
  if (std::abs(s.setpoint - last_setpoint_) > rules_.setpoint_change_tolerance) {
    last_setpoint_ = s.setpoint;
    settle_until_ = t + rules_.settle_allowance_min;
    deviating_ = false;
    if (above_) above_since_ = t;
  }
  const double e = s.setpoint - s.c_b;
  const double mag = std::abs(e);
  out.deviation = e;
  if (mag > rules_.deviation_limit) {
    if (!above_) above_since_ = t;
    above_ = true;
  } else if (mag < rules_.deviation_clear_fraction * rules_.deviation_limit || std::isnan(e)) {
    above_ = false;
    deviating_ = false;
  }
  if (!above_) return;
  const double hold = rules_.deviation_time_constants * rules_.process_time_constant_min;
  const double timed = t - std::max(above_since_, settle_until_);  // the settle allowance does not count
  if (timed > hold) deviating_ = true;
  out.deviating_for_min = t - above_since_;
  out.deviating = deviating_;
  if (!deviating_) return;
  out.deviation_text = "|r - C_B| = " + num(mag) + " mol/L (r = " + num(s.setpoint) + ", C_B = " + num(s.c_b) +
                       " mol/L) above " + num(rules_.deviation_limit) + " mol/L for " + num(out.deviating_for_min) +
                       " min (alarm after " + num(hold) + " min = " + num(rules_.deviation_time_constants) + " x " +
                       num(rules_.process_time_constant_min) + " min)";
}

void ControlPerformanceMonitor::updateOscillation(const PerformanceSample& s, double dt, PerformanceState& out) {
  const double t = s.model_time_min;
  const double e = s.setpoint - s.c_b;
  if (std::isfinite(e)) {
    // The sign changes only beyond the band, so noise around zero does not cut a half period.
    int sign = sign_;
    if (e > rules_.crossing_band) sign = 1;
    else if (e < -rules_.crossing_band) sign = -1;
    if (sign_ != 0 && sign != sign_) {
      // One half period ended: a load disturbance if its IAE and its peak are beyond a's.
      if (iae_ > rules_.iaeLimit() && peak_ >= rules_.oscillation_amplitude) {
        detections_.push_back(t);
        // Only whether the count exceeds n_lim matters: the newest n_lim + 1 decide it.
        while (detections_.size() > static_cast<std::size_t>(rules_.detection_limit) + 1) detections_.pop_front();
      }
      iae_ = peak_ = 0.0;
    }
    sign_ = sign;
    iae_ += std::abs(e) * dt;
    peak_ = std::max(peak_, std::abs(e));
  }
  while (!detections_.empty() && detections_.front() < t - rules_.supervision_window_min) detections_.pop_front();
  const int count = static_cast<int>(detections_.size());
  if (count > rules_.detection_limit) oscillating_ = true;
  else if (count < rules_.detection_limit) oscillating_ = false;
  out.load_disturbances = count;
  out.oscillating = oscillating_;
  if (!oscillating_) return;
  out.oscillation_text = std::string(count > rules_.detection_limit ? "more than " : "") +
                         std::to_string(std::min(count, rules_.detection_limit)) + " load disturbances (IAE > " +
                         num(rules_.iaeLimit()) + " mol min/L between zero crossings of r - C_B) in " +
                         num(rules_.supervision_window_min) + " min (limit " + std::to_string(rules_.detection_limit) +
                         "): the loop oscillates";
}

}  // namespace cstr
