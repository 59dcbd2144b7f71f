#include "cstr/reactor_model.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "cstr/validation.hpp"

namespace cstr {

void VanDeVusseParams::validate() const {
  requirePositive("k1", k1);
  requirePositive("k2", k2);
  requirePositive("k3", k3);
  requireNonNegative("caf_s", caf_s);
  requireNonNegative("d_s", d_s);
}

ReactorState reactorDerivatives(const VanDeVusseParams& p, const ReactorState& x, double d, double caf) {
  return {d * (caf - x.ca) - p.k1 * x.ca - p.k3 * x.ca * x.ca,  // eq. 11 with the parentheses restored
          -d * x.cb + p.k1 * x.ca - p.k2 * x.cb};               // eq. 12 with the dilution sign corrected
}

std::array<double, 4> reactorJacobian(const VanDeVusseParams& p, const ReactorState& x, double d) {
  return {-d - p.k1 - 2.0 * p.k3 * x.ca, 0.0, p.k1, -d - p.k2};
}

ReactorState steadyState(const VanDeVusseParams& p, double d, double caf) {
  requireNonNegative("dilution rate D", d);
  requireNonNegative("feed concentration C_Af", caf);
  // k3 CA^2 + (k1 + D) CA - D CAf = 0; the root below avoids cancellation for small D CAf.
  const double b = p.k1 + d;
  const double c = d * caf;
  const double ca = 2.0 * c / (b + std::sqrt(b * b + 4.0 * p.k3 * c));
  return {ca, p.k1 * ca / (d + p.k2)};
}

std::vector<SteadyStatePoint> steadyStateCurve(const VanDeVusseParams& p, double caf, double d_lo, double d_hi, int n) {
  if (n < 2) throw std::invalid_argument("steadyStateCurve: n = " + std::to_string(n) + ", must be >= 2");
  std::vector<SteadyStatePoint> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double d = d_lo + (d_hi - d_lo) * i / (n - 1);
    out.push_back({d, steadyState(p, d, caf).cb});
  }
  return out;
}

SteadyStatePoint maximumProduct(const VanDeVusseParams& p, double caf) {
  // C_B(D) is unimodal on D >= 0 (0 at D = 0 and as D -> inf): golden-section search.
  double a = 0.0;
  double b = 50.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double x1 = b - g * (b - a);
  double x2 = a + g * (b - a);
  double f1 = steadyState(p, x1, caf).cb;
  double f2 = steadyState(p, x2, caf).cb;
  while (b - a > 1e-10) {
    if (f1 < f2) {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + g * (b - a);
      f2 = steadyState(p, x2, caf).cb;
    } else {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - g * (b - a);
      f1 = steadyState(p, x1, caf).cb;
    }
  }
  const double d = 0.5 * (a + b);
  return {d, steadyState(p, d, caf).cb};
}

ReachableSet reachableSet(const VanDeVusseParams& p, double caf, double d_min, double d_max) {
  requireNonNegative("d_min", d_min);
  if (!(d_max > d_min)) throw std::invalid_argument("reachableSet: d_max must exceed d_min");
  const SteadyStatePoint top = maximumProduct(p, caf);
  const double cb_a = steadyState(p, d_min, caf).cb;
  const double cb_b = steadyState(p, d_max, caf).cb;
  ReachableSet r;
  r.cb_lo = std::min(cb_a, cb_b);
  if (top.d >= d_min && top.d <= d_max) {
    r.cb_hi = top.cb;
    r.d_at_max = top.d;
  } else {
    r.cb_hi = std::max(cb_a, cb_b);
    r.d_at_max = cb_a > cb_b ? d_min : d_max;
  }
  return r;
}

std::vector<double> inputsForSetpoint(const VanDeVusseParams& p, double caf, double cb) {
  const SteadyStatePoint top = maximumProduct(p, caf);
  if (cb > top.cb || cb < 0.0) return {};
  auto bisect = [&](double lo, double hi, bool rising) {
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      const bool below = steadyState(p, mid, caf).cb < cb;
      if (below == rising) lo = mid;
      else hi = mid;
    }
    return 0.5 * (lo + hi);
  };
  std::vector<double> out{bisect(0.0, top.d, true)};
  if (cb > 0.0 && cb < top.cb) {
    // Beyond the peak C_B falls again; find the right branch up to a large but finite D.
    double hi = top.d * 2.0;
    while (steadyState(p, hi, caf).cb > cb && hi < 1e6) hi *= 2.0;
    out.push_back(bisect(top.d, hi, false));
  }
  return out;
}

}  // namespace cstr
