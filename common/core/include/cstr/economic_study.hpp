#pragma once
// The economic mode's study (mpc's max_yield, `cstr-sim economic`, docs/mpc.md): where C_B should
// be as high as the plant holds, what a run gives up against the most product the plant holds at
// each instant's feed (the top of C_B(D) at C_Af(t), maximumProduct), through a feed that drifts
// and is not measured.
#include <span>
#include <vector>

#include "cstr/closed_loop.hpp"
#include "cstr/cvode_integrator.hpp"
#include "cstr/reactor_model.hpp"

namespace cstr {

struct YieldLoss {
  double lost = 0.0;     // integral of (C_B*(C_Af(t)) - C_B(t)) dt [mol min/L]
  double optimum = 0.0;  // integral of C_B*(C_Af(t)) dt [mol min/L]
  [[nodiscard]] double fraction() const noexcept { return optimum > 0.0 ? lost / optimum : 0.0; }
};

/// Over the samples with t in [from, to] (trapezoids; each sample's C_Af is its own `caf`).
/// Throws ParameterError when fewer than two samples lie in the window.
YieldLoss yieldLoss(const VanDeVusseParams& model, std::span<const ClosedLoopSample> run, double from, double to);

/// The experiment: the reactor `model` settled at the guard's cap for C_Af = feed_from (where the
/// economic mode rests), the feed ramped to feed_to over [ramp_start, ramp_end], unmeasured, and
/// held to t_end. The law runs behind ControlSession with the yield-peak guard, as live: a
/// setpoint above what the feed allows is held at the reachable maximum.
struct FeedRamp {
  double feed_from = 9.0, feed_to = 11.0;    // [mol/L]: the optimum C_B moves from 1.058 to 1.365
  double ramp_start = 5.0, ramp_end = 25.0;  // [min]
  double t_end = 35.0;                       // [min]
  double setpoint = 1.266;                   // [mol/L], the peak at C_Af = 10 (ignored by max_yield)
  double dt = 0.01;                          // [min]
  InputLimits limits{0.0, 5.0};
  CvodeOptions cvode;
};
std::vector<ClosedLoopSample> runFeedRamp(const VanDeVusseParams& model, Controller& law, const FeedRamp& ramp);

}  // namespace cstr
