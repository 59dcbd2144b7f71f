#pragma once
// In-process sampled closed loop: at each sample k the controller reads y_k and r_k, its input
// u_k is held over [t_k, t_k + dt] (ZOH). The DDS lock-step plant reproduces exactly this order.
#include <cstddef>
#include <optional>
#include <vector>

#include "cstr/controller.hpp"
#include "cstr/peak_guard.hpp"
#include "cstr/plant.hpp"

namespace cstr {

/// A value that switches once, at t_switch, from `before` to `after`; with t_ramp > 0 it moves
/// there linearly over [t_switch, t_switch + t_ramp] instead (a feed that drifts).
struct StepSignal {
  double before = 0.0;
  double after = 0.0;
  double t_switch = 0.0;
  double t_ramp = 0.0;  // [min]
  [[nodiscard]] double at(double t) const {
    if (t < t_switch - 1e-12) return before;
    if (t_ramp > 0.0 && t < t_switch + t_ramp) return before + (after - before) * (t - t_switch) / t_ramp;
    return after;
  }
};

struct ClosedLoopSpec {
  double dt = 0.01;     // sample period [min]
  double t_end = 20.0;  // [min]
  StepSignal setpoint;
  StepSignal caf;          // feed concentration (absolute, or deviation for the linear plant)
  double u_initial = 0.0;  // input in force before t = 0 (bumpless activation)
  // Transport delay of the command path, in whole samples: u computed at k reaches the plant at
  // k + delay_samples (u_initial until then). Models the network between controller and plant.
  std::size_t delay_samples = 0;
  // White Gaussian measurement noise the controller sees (the recorded y and ca stay the true
  // plant values, so metrics measure the process, not the sensor). 0 = noise-free [mol/L].
  double noise_sd_cb = 0.0;
  double noise_sd_ca = 0.0;
  unsigned noise_seed = 1;  // fixed: a benchmark run is reproducible to the bit
  // nullopt: the law as designed (the studies); set: as cstr-controller runs it, behind the
  // yield-peak guard (an unreachable setpoint held at the reachable maximum).
  std::optional<PeakGuardRules> peak_guard;
};

struct ClosedLoopSample {
  double t = 0.0;
  double r = 0.0;
  double y = 0.0;
  double u = 0.0;  // the input the plant applies over [t, t + dt]
  double caf = 0.0;
  double ca = 0.0;
};

std::vector<ClosedLoopSample> runClosedLoop(Plant& plant, Controller& controller, const ClosedLoopSpec& spec);

}  // namespace cstr
