#include "cstr/feed_observer.hpp"

#include <algorithm>
#include <cmath>

#include "cstr/validation.hpp"

namespace cstr {

void FeedObserverRules::validate() const {
  requirePositive("omega [1/min]", omega);
  requirePositive("d_floor [1/min]", d_floor);
}

FeedObserver::FeedObserver(VanDeVusseParams model, FeedObserverRules rules) : model_(model), rules_(rules) {
  model_.validate();
  rules_.validate();
}

double FeedObserver::update(double ca, double d, double dt) {
  if (!std::isfinite(ca) || !std::isfinite(d) || !(dt > 0.0)) return caf_;
  const auto& p = model_;
  if (!started_) {
    ca_ = ca;
    // Steady state of eq. 11 solved for C_Af; the nominal feed when D says nothing about it.
    caf_ = d > rules_.d_floor ? ca + (p.k1 * ca + p.k3 * ca * ca) / d : p.caf_s;
    started_ = true;
    return caf_;
  }
  const double w = rules_.omega;
  const double l2 = d > rules_.d_floor ? w * w / d : 0.0;
  // Explicit Euler in steps of at most 0.25 / omega: stable (2 omega h < 2) and accurate; a
  // long gap (a silence) is integrated over its whole length, not one step.
  const int n = std::min(1000, static_cast<int>(std::ceil(dt * 4.0 * w)));
  const double h = dt / n;
  for (int i = 0; i < n; ++i) {
    const double a = d + p.k1 + 2.0 * p.k3 * ca_;
    const double l1 = std::max(2.0 * w - a, 0.0);
    const double innovation = ca - ca_;
    ca_ += h * (d * (caf_ - ca_) - p.k1 * ca_ - p.k3 * ca_ * ca_ + l1 * innovation);
    caf_ = std::max(caf_ + h * l2 * innovation, 0.0);
  }
  return caf_;
}

}  // namespace cstr
