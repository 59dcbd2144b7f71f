#include "cstr/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace cstr {

StepMetrics stepMetrics(std::span<const double> t, std::span<const double> y, std::span<const double> r,
                        std::span<const double> u, const StepWindow& w) {
  const std::size_t n = t.size();
  if (y.size() != n || r.size() != n || u.size() != n)
    throw std::invalid_argument("stepMetrics: t, y, r, u must have the same length");
  if (n < 2) throw std::invalid_argument("stepMetrics: needs at least 2 samples");
  const double delta = w.r_final - w.y0;
  if (delta == 0.0) throw std::invalid_argument("stepMetrics: zero step (r_final == y0)");
  const double nan = std::numeric_limits<double>::quiet_NaN();

  StepMetrics m;
  std::size_t first = 0;
  while (first < n && t[first] < w.t0) ++first;
  if (n - first < 2) throw std::invalid_argument("stepMetrics: fewer than 2 samples after t0");

  // Normalised response: 0 before the step, 1 at the new setpoint.
  auto z = [&](std::size_t k) { return (y[k] - w.y0) / delta; };
  auto crossing = [&](double level) {
    for (std::size_t k = first; k < n; ++k) {
      if (z(k) >= level) {
        if (k == first) return t[k] - w.t0;
        const double f = (level - z(k - 1)) / (z(k) - z(k - 1));
        return t[k - 1] + f * (t[k] - t[k - 1]) - w.t0;
      }
    }
    return nan;
  };
  m.rise_time = crossing(0.9) - crossing(0.1);

  // Settling: find the last sample outside the band; interpolate where it re-enters.
  const double band = 0.02 * std::abs(delta);
  std::size_t last_out = n;  // n = never outside
  for (std::size_t k = n; k-- > first;) {
    if (std::abs(y[k] - w.r_final) > band) {
      last_out = k;
      break;
    }
  }
  if (last_out == n) {
    m.settling_time = 0.0;
  } else if (last_out == n - 1) {
    m.settling_time = nan;  // still outside at the end of the window
  } else {
    const double e0 = std::abs(y[last_out] - w.r_final) - band;
    const double e1 = std::abs(y[last_out + 1] - w.r_final) - band;
    const double f = e0 / (e0 - e1);
    m.settling_time = t[last_out] + f * (t[last_out + 1] - t[last_out]) - w.t0;
  }

  double zmax = -std::numeric_limits<double>::infinity();
  double zmin = std::numeric_limits<double>::infinity();
  std::size_t kmax = first;
  for (std::size_t k = first; k < n; ++k) {
    if (z(k) > zmax) {
      zmax = z(k);
      kmax = k;
    }
    zmin = std::min(zmin, z(k));
  }
  m.overshoot_pct = std::max(0.0, zmax - 1.0) * 100.0;
  m.undershoot_pct = std::max(0.0, -zmin) * 100.0;
  // A peak is a maximum beyond the setpoint that the response comes back from: without overshoot,
  // or with the maximum at the last sample, the window holds no peak (the end of the window is
  // not one).
  m.peak_time = zmax > 1.0 && kmax + 1 < n ? t[kmax] - w.t0 : nan;

  m.u_min = m.u_max = u[first];
  for (std::size_t k = first; k < n; ++k) {
    m.u_min = std::min(m.u_min, u[k]);
    m.u_max = std::max(m.u_max, u[k]);
    if (k > first) m.u_total_variation += std::abs(u[k] - u[k - 1]);
    if (k + 1 < n) {
      const double h = t[k + 1] - t[k];
      const double ea = r[k] - y[k];
      const double eb = r[k + 1] - y[k + 1];
      m.iae += 0.5 * h * (std::abs(ea) + std::abs(eb));
      m.ise += 0.5 * h * (ea * ea + eb * eb);
      m.itae += 0.5 * h * ((t[k] - w.t0) * std::abs(ea) + (t[k + 1] - w.t0) * std::abs(eb));
    }
  }
  return m;
}

}  // namespace cstr

namespace cstr {

StepMetrics disturbanceMetrics(std::span<const double> t, std::span<const double> y, std::span<const double> r,
                               std::span<const double> u, double t0) {
  const std::size_t n = t.size();
  if (y.size() != n || r.size() != n || u.size() != n || n < 2)
    throw std::invalid_argument("disturbanceMetrics: t, y, r, u must have the same length >= 2");
  // Reuse the integrals and input usage of stepMetrics with a dummy unit step, then redefine the
  // shape metrics for a regulatory response.
  StepMetrics m = stepMetrics(t, y, r, u, {t0, 0.0, 1.0});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::size_t first = 0;
  while (first < n && t[first] < t0) ++first;
  const double ref = std::abs(r[n - 1]);
  double emax = 0.0;
  std::size_t kmax = first;
  std::size_t last_out = n;
  for (std::size_t k = first; k < n; ++k) {
    const double e = std::abs(r[k] - y[k]);
    if (e > emax) {
      emax = e;
      kmax = k;
    }
    if (e > 0.02 * ref) last_out = k;
  }
  m.rise_time = nan;
  m.undershoot_pct = 0.0;
  m.overshoot_pct = ref > 0.0 ? 100.0 * emax / ref : nan;
  m.peak_time = t[kmax] - t0;
  if (last_out == n) m.settling_time = 0.0;
  else if (last_out == n - 1) m.settling_time = nan;
  else m.settling_time = t[last_out + 1] - t0;
  return m;
}

}  // namespace cstr
