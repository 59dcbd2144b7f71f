#include "cstr/sliding_surface.hpp"

#include "cstr/validation.hpp"

namespace cstr {

void SlidingModeParameters::validate() const {
  requirePositive("c", c);
  requireNonNegative("k", k);
  requirePositive("phi", phi);
  requireNonNegative("n (surface filter)", derivative_filter_n);
}

SlidingSurface::SlidingSurface(double c, double derivative_filter_n, DerivativeOn derivative_on)
    : c_(c), n_(derivative_filter_n), derivative_on_(derivative_on) {
  requirePositive("c", c);
}

void SlidingSurface::setSlope(double c) {
  requirePositive("c", c);
  c_ = c;
}

void SlidingSurface::reset(double e, double y) {
  previous_signal_ = derivative_on_ == DerivativeOn::Error ? e : -y;
  error_rate_ = 0.0;
  s_ = c_ * e;
  has_previous_ = true;
}

double SlidingSurface::update(double e, double dt, double y) {
  requirePositive("dt", dt);
  if (!has_previous_) reset(e, y);
  const double signal = derivative_on_ == DerivativeOn::Error ? e : -y;
  const double raw = (signal - previous_signal_) / dt;
  error_rate_ = n_ > 0.0 ? (error_rate_ + n_ * dt * raw) / (1.0 + n_ * dt) : raw;
  previous_signal_ = signal;
  s_ = error_rate_ + c_ * e;  // eq. 28
  return s_;
}

double switchingTerm(const SlidingModeParameters& p, double s) {
  if (p.switching == SwitchingFunction::Sign) return s > 0.0 ? p.k : (s < 0.0 ? -p.k : 0.0);
  const double r = s / p.phi;
  return p.k * (r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r));
}

}  // namespace cstr
