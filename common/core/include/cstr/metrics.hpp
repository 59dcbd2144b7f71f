#pragma once
// Step-response and performance metrics; exact definitions in docs/metrics.md. All times are
// measured from the step instant t0, in minutes. A metric that is undefined on the window (the
// response never reaches 90 %, never settles) is NaN, never a made-up number.
#include <span>

namespace cstr {

struct StepMetrics {
  double rise_time = 0.0;      // t90 - t10, first crossings, linearly interpolated
  double settling_time = 0.0;  // last exit from the +-2 % band around the final setpoint
  double overshoot_pct = 0.0;  // max(0, peak beyond the setpoint) / |step| * 100
  double peak_time = 0.0;      // time of the first maximum beyond the setpoint; NaN without one
  double iae = 0.0;            // int |e| dt
  double ise = 0.0;            // int e^2 dt
  double itae = 0.0;           // int (t - t0) |e| dt
  double u_min = 0.0;
  double u_max = 0.0;
  double u_total_variation = 0.0;  // sum |u_k - u_(k-1)|
  double undershoot_pct = 0.0;     // inverse response: max excursion against the step direction
};

struct StepWindow {
  double t0 = 0.0;       // step instant
  double y0 = 0.0;       // output before the step
  double r_final = 1.0;  // setpoint after the step
};

/// t, y, r, u sampled at the same instants (t ascending, t[0] >= w.t0 is not required; samples
/// before t0 are ignored). Integrals use the trapezoidal rule.
StepMetrics stepMetrics(std::span<const double> t, std::span<const double> y, std::span<const double> r,
                        std::span<const double> u, const StepWindow& w);

}  // namespace cstr

namespace cstr {

/// Regulatory (disturbance) response at constant setpoint r: rise_time is NaN; overshoot_pct is
/// the peak deviation max|e| as a percentage of |r|; peak_time is when it occurs; settling_time is
/// the last exit from the band |e| <= 2 % |r|; integrals and input usage as for a step.
StepMetrics disturbanceMetrics(std::span<const double> t, std::span<const double> y, std::span<const double> r,
                               std::span<const double> u, double t0);

}  // namespace cstr
