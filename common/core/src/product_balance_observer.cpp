#include "cstr/product_balance_observer.hpp"

#include <algorithm>
#include <cmath>

#include "cstr/validation.hpp"

namespace cstr {

void ProductBalanceObserverRules::validate() const { requirePositive("omega [1/min]", omega); }

ProductBalanceObserver::ProductBalanceObserver(VanDeVusseParams model, ProductBalanceObserverRules rules)
    : model_(model), rules_(rules) {
  model_.validate();
  rules_.validate();
}

void ProductBalanceObserver::update(double cb, double ca, double d, double dt) {
  if (!std::isfinite(cb) || !std::isfinite(ca) || !std::isfinite(d) || !(dt > 0.0)) return;
  const auto& p = model_;
  if (!started_) {
    cb_ = cb;
    w_ = (d + p.k2) * cb - p.k1 * ca;  // eq. 12 at steady state, solved for w
    started_ = true;
    return;
  }
  const double w = rules_.omega;
  const double l1 = std::max(2.0 * w - d - p.k2, 0.0);
  const double l2 = w * w;
  // Explicit Euler in steps of at most 0.25 / omega, as FeedObserver: stable and accurate; a
  // silence is integrated over its whole length.
  const int n = std::min(1000, static_cast<int>(std::ceil(dt * 4.0 * w)));
  const double h = dt / n;
  for (int i = 0; i < n; ++i) {
    const double innovation = cb - cb_;
    cb_ += h * (-d * cb_ + p.k1 * ca - p.k2 * cb_ + w_ + l1 * innovation);
    w_ += h * l2 * innovation;
  }
}

}  // namespace cstr
