#include "cstr/closed_loop.hpp"

#include <cmath>
#include <deque>

#include "cstr/validation.hpp"

namespace cstr {

std::vector<ClosedLoopSample> runClosedLoop(Plant& plant, Controller& controller, const ClosedLoopSpec& spec) {
  requirePositive("dt", spec.dt);
  requirePositive("t_end", spec.t_end);
  const auto n = static_cast<std::size_t>(std::llround(spec.t_end / spec.dt));
  std::vector<ClosedLoopSample> out;
  out.reserve(n + 1);
  controller.activate(spec.u_initial, spec.setpoint.at(-1e9), plant.output());
  double u = spec.u_initial;
  std::deque<double> in_flight(spec.delay_samples, spec.u_initial);
  for (std::size_t k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * spec.dt;
    const double y = plant.output();
    const double r = spec.setpoint.at(t);
    const double caf = spec.caf.at(t);
    if (k < n) {
      in_flight.push_back(controller.update(r, y, spec.dt));
      u = in_flight.front();
      in_flight.pop_front();
    }
    out.push_back({t, r, y, u, caf, plant.state().ca});
    if (k < n) plant.step(u, caf, spec.dt);
  }
  return out;
}

}  // namespace cstr
