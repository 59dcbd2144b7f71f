#include "cstr/imc_pid_tuning.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "cstr/validation.hpp"

namespace cstr {

PidGains ImcPidTuning::fromModel(const SecondOrderRhpZero& m, double lambda) {
  requirePositive("lambda", lambda);
  requirePositive("Kp", m.kp);
  requirePositive("tau", m.tau);
  requirePositive("zeta", m.zeta);
  requireNonNegative("beta", m.beta);
  const double tau_i = 2.0 * m.zeta * m.tau;
  const double tau_d = m.tau / (2.0 * m.zeta);
  const double kc = tau_i / (m.kp * (m.beta + lambda));
  return {kc, kc / tau_i, kc * tau_d};
}

PidGains ImcPidTuning::paperPrinted() { return {1.7258, 2.00035, 0.3654}; }

PidGains ImcPidTuning::derivedFromModel(const VanDeVusseParams& p, double lambda) {
  const auto op = operatingPoint(p, p.d_s, p.caf_s);
  return fromModel(normalise(transferFunction(linearize(p, op), 0)), lambda);
}

PidGains paperZieglerNicholsGains() { return {0.20, 0.95, 0.23}; }

UltimateCycle ultimateCycle(const TransferFunction2& g) {
  // Characteristic polynomial under P control: s^2 + (a1 + K b1) s + (a0 + K b0). With b1 < 0
  // (the RHP zero) the s-coefficient vanishes at Ku = -a1/b1 and the loop oscillates at
  // w^2 = a0 + Ku b0.
  if (!(g.b1 < 0.0)) throw std::invalid_argument("ultimateCycle: no finite ultimate gain (b1 >= 0)");
  const double ku = -g.a1 / g.b1;
  const double w = std::sqrt(g.a0 + ku * g.b0);
  return {ku, 2.0 * std::numbers::pi / w};
}

PidGains zieglerNicholsPid(const UltimateCycle& u) {
  const double kc = 0.6 * u.ku;
  const double tau_i = u.pu / 2.0;
  const double tau_d = u.pu / 8.0;
  return {kc, kc / tau_i, kc * tau_d};
}

}  // namespace cstr
