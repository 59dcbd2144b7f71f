#include "cstr/closed_loop.hpp"

#include <cmath>
#include <deque>
#include <random>

#include "cstr/validation.hpp"

namespace cstr {

std::vector<ClosedLoopSample> runClosedLoop(Plant& plant, Controller& controller, const ClosedLoopSpec& spec) {
  requirePositive("dt", spec.dt);
  requirePositive("t_end", spec.t_end);
  const auto n = static_cast<std::size_t>(std::llround(spec.t_end / spec.dt));
  std::vector<ClosedLoopSample> out;
  out.reserve(n + 1);
  requireNonNegative("noise_sd_cb", spec.noise_sd_cb);
  requireNonNegative("noise_sd_ca", spec.noise_sd_ca);
  std::mt19937_64 rng(spec.noise_seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  // Noise-free loops draw nothing, so their trajectories are those of the loop without noise.
  const bool noisy = spec.noise_sd_cb > 0.0 || spec.noise_sd_ca > 0.0;
  auto measure = [&]() -> ProcessMeasurement {
    const ReactorState x = plant.state();
    ProcessMeasurement y{plant.output(), x.ca};
    if (noisy) {
      y.c_b += spec.noise_sd_cb * unit(rng);
      y.c_a += spec.noise_sd_ca * unit(rng);
    }
    return y;
  };
  controller.activate(spec.u_initial, spec.setpoint.at(-1e9), measure());
  double u = spec.u_initial;
  std::deque<double> in_flight(spec.delay_samples, spec.u_initial);
  for (std::size_t k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * spec.dt;
    const double y = plant.output();
    const double r = spec.setpoint.at(t);
    const double caf = spec.caf.at(t);
    if (k < n) {
      in_flight.push_back(controller.update(r, measure(), spec.dt));
      u = in_flight.front();
      in_flight.pop_front();
    }
    out.push_back({t, r, y, u, caf, plant.state().ca});
    if (k < n) plant.step(u, caf, spec.dt);
  }
  return out;
}

}  // namespace cstr
