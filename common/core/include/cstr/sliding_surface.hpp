#pragma once
// Sliding surface of paper eq. 27-28 for n = 2: S = de/dt + c e, with de/dt estimated by a
// backward difference (optionally low-pass filtered), and the discontinuous control of eq. 29,
// U_D = K sgn(S), or its boundary-layer form K sat(S / phi). With the derivative on the
// measurement, de/dt is replaced by -dy/dt (equal at a constant setpoint): a setpoint step then
// moves S by c dr only, not by dr / dt.
#include "cstr/controller.hpp"

namespace cstr {

enum class SwitchingFunction { Sign, BoundaryLayer };

struct SlidingModeParameters {
  double c = 0.1;  // surface slope [1/min]   (paper: 0.1)
  double k = 0.1;  // switching gain [1/min]  (paper: 0.1)
  SwitchingFunction switching = SwitchingFunction::Sign;
  double phi = 0.1;                  // boundary-layer width [mol/(L min)], used with BoundaryLayer
  double derivative_filter_n = 0.0;  // [1/min]; 0 = plain difference
  void validate() const;
};

class SlidingSurface {
 public:
  explicit SlidingSurface(double c = 0.1, double derivative_filter_n = 0.0,
                          DerivativeOn derivative_on = DerivativeOn::Error);
  /// Start from error e (measurement y) with de/dt = 0.
  void reset(double e, double y = 0.0);
  /// S for the new error sample e and measurement y, dt in minutes (y is used only with the
  /// derivative on the measurement).
  double update(double e, double dt, double y = 0.0);
  [[nodiscard]] double value() const noexcept { return s_; }
  void setSlope(double c);
  void setFilter(double n) { n_ = n; }

 private:
  double c_;
  double n_;
  DerivativeOn derivative_on_;
  double previous_signal_ = 0.0;  // e or -y
  double error_rate_ = 0.0;
  double s_ = 0.0;
  bool has_previous_ = false;
};

/// U_D of eq. 29 (with the "=" the extraction lost).
double switchingTerm(const SlidingModeParameters& p, double s);

}  // namespace cstr
