#include "cstr/peak_guard.hpp"

#include <algorithm>
#include <cmath>

#include "cstr/validation.hpp"

namespace cstr {

const char* toString(Branch b) noexcept { return b == Branch::Low ? "low" : "high"; }

void PeakGuardRules::validate() const {
  model.validate();
  limits.validate();
  requireNonNegative("u_min [1/min]", limits.u_min);
  requireInRange("margin", margin, 0.0, 0.5);
  requirePositive("recovery_rate [1/min per min]", recovery_rate);
}

PeakGuard::PeakGuard(PeakGuardRules rules) : rules_(rules) { rules_.validate(); }

SteadyStatePoint PeakGuard::peak(double caf) const {
  if (caf != cached_caf_) {
    cached_peak_ = maximumProduct(rules_.model, caf);
    cached_caf_ = caf;
  }
  return cached_peak_;
}

ReachableSet PeakGuard::reachable(double caf) const {
  const PeakAssessment a = assess(caf, 0.0, rules_.limits.u_min, 1.0);
  return {steadyState(rules_.model, rules_.limits.u_min, a.caf).cb, a.cb_limit, a.u_limit};
}

PeakAssessment PeakGuard::assess(double caf, double requested, double u_applied, double dt) const {
  PeakAssessment a;
  // A feed that is not a number or not physical says nothing: assess the nominal one.
  a.caf = std::isfinite(caf) && caf >= 0.0 ? caf : rules_.model.caf_s;
  const SteadyStatePoint top = peak(a.caf);
  a.d_peak = top.d;
  a.cb_peak = top.cb;
  a.u_limit = std::max(rules_.limits.u_min, std::min(rules_.limits.u_max, (1.0 - rules_.margin) * top.d));
  a.cb_limit = steadyState(rules_.model, a.u_limit, a.caf).cb;
  a.requested = requested;
  a.setpoint = std::clamp(requested, 0.0, a.cb_limit);
  if (!std::isfinite(requested)) a.setpoint = requested;  // the session skips such a sample
  a.branch = std::isfinite(u_applied) && u_applied > top.d ? Branch::High : Branch::Low;
  a.u_cap = a.u_limit;
  // Past the limit: descend from where the plant is, so the first guarded output is no jump.
  if (std::isfinite(u_applied) && u_applied > a.u_limit && dt > 0.0)
    a.u_cap = std::max(a.u_limit, u_applied - rules_.recovery_rate * dt);
  return a;
}

}  // namespace cstr
