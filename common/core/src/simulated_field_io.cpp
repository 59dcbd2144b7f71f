#include "cstr/simulated_field_io.hpp"

#include <utility>

#include "cstr/validation.hpp"

namespace cstr {

SimulatedFieldIo::SimulatedFieldIo(VanDeVusseParams params, ReactorState x0, double period, CvodeOptions options)
    : reactor_(params, x0, options), period_(period), command_{params.d_s, params.caf_s} {
  requirePositive("period [min]", period);
}

FieldReading SimulatedFieldIo::read() {
  if (started_) {
    try {
      reactor_.step(command_.d, command_.c_af, period_);
    } catch (const std::exception& e) {
      // Never stop the loop: report, and continue from the last good state.
      events_.push_back({"plant.integration_failed", e.what(), FieldSeverity::Critical, command_.d});
      reactor_.restart(reactor_.state());
    }
  }
  started_ = true;
  return {reactor_.state(), Quality::Good, "", false, std::nullopt};
}

void SimulatedFieldIo::write(const FieldCommand& command) { command_ = command; }

std::vector<FieldEvent> SimulatedFieldIo::takeEvents() { return std::exchange(events_, {}); }

}  // namespace cstr
