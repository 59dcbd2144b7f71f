#pragma once
// Sliding surface of paper eq. 27-28 for n = 2: S = de/dt + c e, with de/dt estimated by a
// backward difference (optionally low-pass filtered), and the discontinuous control of eq. 29,
// U_D = K sgn(S), or its boundary-layer form K sat(S / phi).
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
  explicit SlidingSurface(double c = 0.1, double derivative_filter_n = 0.0);
  /// Start from error e with de/dt = 0.
  void reset(double e);
  /// S for the new error sample e, dt in minutes.
  double update(double e, double dt);
  [[nodiscard]] double value() const noexcept { return s_; }
  void setSlope(double c);
  void setFilter(double n) { n_ = n; }

 private:
  double c_;
  double n_;
  double previous_error_ = 0.0;
  double error_rate_ = 0.0;
  double s_ = 0.0;
  bool has_previous_ = false;
};

/// U_D of eq. 29 (with the "=" the extraction lost).
double switchingTerm(const SlidingModeParameters& p, double s);

}  // namespace cstr
