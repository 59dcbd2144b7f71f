#include "cstr/closed_loop.hpp"

#include <cmath>
#include <deque>
#include <random>
#include <stdexcept>
#include <string>

#include "cstr/control_session.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {
constexpr std::string_view kStudyController = "study";  // the loop's one controller
}  // namespace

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
  // The law runs as cstr-controller runs it (ControlSession), without the yield-peak guard unless
  // the spec names one: the studies measure the laws as designed. It starts at the steady state
  // before the step at t = 0 (the setpoint's `before`), and answers from t = 0, with the plant
  // applying every command.
  ControlSession session({std::string(kStudyController), spec.dt}, controller, spec.peak_guard);
  auto sample = [&](uint64_t seq, double t, double r, double u_in_force) {
    const ProcessMeasurement y = measure();
    Sample m;
    m.seq = seq;
    m.model_time = t;
    m.setpoint = r;
    m.c_b = y.c_b;
    m.c_a = y.c_a;
    m.u_applied = u_in_force;
    m.applied_controller = kStudyController;
    m.plant_applies_commands = true;
    return m;
  };
  if (const Answer a = session.activateOn(sample(0, -spec.dt, spec.setpoint.at(-1e9), spec.u_initial));
      a.kind != Answer::Kind::Answered)
    throw ParameterError("the law cannot start from the initial state: " + a.fault);
  double u = spec.u_initial;
  double commanded = spec.u_initial;  // held over a sample the session skips (a non-finite one)
  std::deque<double> in_flight(spec.delay_samples, spec.u_initial);
  for (std::size_t k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * spec.dt;
    const double y = plant.output();
    const double r = spec.setpoint.at(t);
    const double caf = spec.caf.at(t);
    if (k < n) {
      const Answer a = session.onSample(sample(k + 1, t, r, u));
      if (a.kind == Answer::Kind::Faulted)
        throw std::runtime_error("the control law failed at t = " + std::to_string(t) + " min: " + a.fault);
      if (a.kind == Answer::Kind::Answered) commanded = a.u;
      in_flight.push_back(commanded);
      u = in_flight.front();
      in_flight.pop_front();
    }
    out.push_back({t, r, y, u, caf, plant.state().ca});
    if (k < n) plant.step(u, caf, spec.dt);
  }
  return out;
}

}  // namespace cstr
