#include "cstr/economic_study.hpp"

#include <string>

#include "cstr/peak_guard.hpp"
#include "cstr/plant.hpp"
#include "cstr/validation.hpp"

namespace cstr {

YieldLoss yieldLoss(const VanDeVusseParams& model, std::span<const ClosedLoopSample> run, double from, double to) {
  YieldLoss out;
  const ClosedLoopSample* prev = nullptr;
  double best_prev = 0.0;
  std::size_t n = 0;
  for (const auto& s : run) {
    if (s.t < from - 1e-12 || s.t > to + 1e-12) continue;
    const double best = maximumProduct(model, s.caf).cb;
    if (prev != nullptr) {
      const double h = s.t - prev->t;
      out.optimum += 0.5 * h * (best + best_prev);
      out.lost += 0.5 * h * ((best - s.y) + (best_prev - prev->y));
    }
    prev = &s;
    best_prev = best;
    ++n;
  }
  if (n < 2)
    throw ParameterError("yield loss: " + std::to_string(n) + " sample(s) in [" + std::to_string(from) + ", " +
                         std::to_string(to) + "] min; allowed: at least 2");
  return out;
}

std::vector<ClosedLoopSample> runFeedRamp(const VanDeVusseParams& model, Controller& law, const FeedRamp& r) {
  PeakGuardRules guard;
  guard.model = model;
  guard.limits = r.limits;
  const double u0 = (1.0 - guard.margin) * maximumProduct(model, r.feed_from).d;
  const ReactorState x0 = steadyState(model, u0, r.feed_from);
  NonlinearReactorPlant plant(model, x0, r.cvode);
  ClosedLoopSpec spec;
  spec.dt = r.dt;
  spec.t_end = r.t_end;
  spec.setpoint = {x0.cb, r.setpoint, 0.0};
  spec.caf = {r.feed_from, r.feed_to, r.ramp_start, r.ramp_end - r.ramp_start};
  spec.u_initial = u0;
  spec.peak_guard = guard;
  return runClosedLoop(plant, law, spec);
}

}  // namespace cstr
