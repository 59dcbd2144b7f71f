#include "cstr/tuning_bounds.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <sstream>
#include <unsupported/Eigen/MatrixFunctions>

#include "cstr/cascade_sliding_mode_controller.hpp"
#include "cstr/linearization.hpp"
#include "cstr/sliding_mode_analysis.hpp"
#include "cstr/validation.hpp"
#include "cstr/number_text.hpp"

namespace cstr {

namespace {

constexpr double kPi = 3.14159265358979323846;

/// x+ = a x + b u, y = c x + d u.
struct DiscreteSiso {
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  Eigen::RowVectorXd c;
  double d = 0.0;
  [[nodiscard]] std::complex<double> at(std::complex<double> z) const {
    const auto n = a.rows();
    const Eigen::MatrixXcd m = z * Eigen::MatrixXcd::Identity(n, n) - a.cast<std::complex<double>>();
    const Eigen::VectorXcd x = m.partialPivLu().solve(b.cast<std::complex<double>>());
    return (c.cast<std::complex<double>>() * x)(0) + d;
  }
};

/// Exact discretisation for an input held over each sample (augmented matrix exponential).
DiscreteSiso zeroOrderHold(const Eigen::MatrixXd& a, const Eigen::VectorXd& b, const Eigen::RowVectorXd& c, double dt) {
  const auto n = a.rows();
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n + 1, n + 1);
  m.topLeftCorner(n, n) = a * dt;
  m.topRightCorner(n, 1) = b * dt;
  const Eigen::MatrixXd e = m.exp();
  return {e.topLeftCorner(n, n), e.topRightCorner(n, 1), c, 0.0};
}

/// e -> u of PidController::updateWithOffset without saturation: the integrator is updated
/// before the output (I_k = I_(k-1) + Ki dt e_k), the derivative is the backward difference or
/// its backward-Euler filter Kd N (1 - 1/z) / (1 + N dt - 1/z). State [I, e_(k-1), D_(k-1)].
DiscreteSiso discretePid(const PidGains& g, double n, double dt) {
  const double gd = n > 0.0 ? g.kd * n / (1.0 + n * dt) : g.kd / dt;  // weight of the new difference
  const double hd = n > 0.0 ? 1.0 / (1.0 + n * dt) : 0.0;             // weight of the old D
  DiscreteSiso s;
  s.a = Eigen::Matrix3d::Zero();
  // Without integral action I is the constant bias of activate(): not a mode of the loop.
  s.a(0, 0) = g.ki > 0.0 ? 1.0 : 0.0;
  s.a(2, 1) = -gd;
  s.a(2, 2) = hd;
  s.b = Eigen::Vector3d(g.ki * dt, 1.0, gd);
  s.c = Eigen::RowVector3d(1.0, -gd, hd);
  s.d = g.kp + g.ki * dt + gd;
  return s;
}

/// The loop the config closes, split into plant and law.
struct SampledLoop {
  DiscreteSiso plant;  // strictly proper
  DiscreteSiso law;
};

SampledLoop loopOf(const ControllerConfig& c, double dt) {
  const VanDeVusseParams& m = c.model;
  const PidGains g = resolveGains(c);
  if (c.algorithm == Algorithm::CascadeSmc) {
    // C_A* -> C_A: the inner sliding loop inside its layer, dsigma/dt = -(eta/phi_ca) sigma (eq. SM-4);
    // C_A -> C_B: eq. SM-7, Ko (-beta s + 1) / (tau s + 1). States [C_A, x2] with C_B = Ko (x2 - beta dx2/dt).
    const CascadeOuterModel o = cascadeOuterModel(m, m.d_s, m.caf_s);
    const double ti = c.phi_ca / c.eta;
    Eigen::Matrix2d a;
    a << -1.0 / ti, 0.0, 1.0 / o.tau, -1.0 / o.tau;
    const Eigen::Vector2d b(1.0 / ti, 0.0);
    const Eigen::RowVector2d cy(-o.ko * o.beta / o.tau, o.ko * (1.0 + o.beta / o.tau));
    return {zeroOrderHold(a, b, cy, dt), discretePid(g, 0.0, dt)};
  }
  const StateSpace ss = linearize(m, operatingPoint(m, m.d_s, m.caf_s));
  return {zeroOrderHold(ss.A, ss.B.col(0), ss.C, dt), discretePid(g, c.derivative_filter_n, dt)};
}

double closedLoopRadius(const SampledLoop& l) {
  // u = C_c z + D_c e, e = -y = -C_p x (the setpoint does not enter the loop's stability).
  const auto np = l.plant.a.rows(), nc = l.law.a.rows();
  Eigen::MatrixXd f(np + nc, np + nc);
  f.topLeftCorner(np, np) = l.plant.a - l.plant.b * l.law.d * l.plant.c;
  f.topRightCorner(np, nc) = l.plant.b * l.law.c;
  f.bottomLeftCorner(nc, np) = -l.law.b * l.plant.c;
  f.bottomRightCorner(nc, nc) = l.law.a;
  return f.eigenvalues().cwiseAbs().maxCoeff();
}

std::complex<double> loopGain(const SampledLoop& l, double w, double dt) {
  const std::complex<double> z = std::polar(1.0, w * dt);
  return l.law.at(z) * l.plant.at(z);
}

/// The root of f on [lo, hi], f(lo) and f(hi) of opposite signs.
template <typename F>
double bisect(F f, double lo, double hi) {
  const bool rising = f(lo) < 0.0;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    ((f(mid) < 0.0) == rising ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::string number(double v) { return significant(v, 4); }

std::string where(const ControllerConfig& c, double dt) {
  std::string s = std::string(toString(c.algorithm));
  if (c.algorithm == Algorithm::Smc || c.algorithm == Algorithm::Hybrid)
    s += c.smc.switching == SwitchingFunction::BoundaryLayer ? ", switching=sat" : ", switching=sign";
  return s + ", dt = " + number(dt) + " min";
}

}  // namespace

LoopMargins sampledLoopMargins(const ControllerConfig& c, double dt) {
  requirePositive("dt", dt);
  c.validate();
  const SampledLoop l = loopOf(c, dt);
  LoopMargins out;
  out.spectral_radius = closedLoopRadius(l);
  // Sweep 0 < w <= pi/dt (Nyquist) on a log grid; each sign change of Im L (with Re L < 0) is a
  // phase crossover, each sign change of |L| - 1 a gain crossover, refined by bisection.
  // 600 points (130 a decade) find every crossover of these loops, whose resonances are broad;
  // bisection then refines each one. A tune is checked on the controller's loop thread: about
  // 0.5 ms, against the 10 ms period.
  const double w_nyquist = kPi / dt;
  const int n = 600;
  const double w0 = 1e-4;
  auto im = [&](double w) { return loopGain(l, w, dt).imag(); };
  auto mag = [&](double w) { return std::abs(loopGain(l, w, dt)) - 1.0; };
  auto consider_phase = [&](double w) {
    const std::complex<double> v = loopGain(l, w, dt);
    if (v.real() >= 0.0) return;
    const double gm = 1.0 / std::abs(v);
    if (gm < out.gain_margin) {
      out.gain_margin = gm;
      out.phase_crossover = w;
    }
  };
  auto consider_gain = [&](double w) {
    const double pm = 180.0 + std::arg(loopGain(l, w, dt)) * 180.0 / kPi;
    if (pm < out.phase_margin_deg) {
      out.phase_margin_deg = pm;
      out.gain_crossover = w;
    }
  };
  double w_prev = w0;
  std::complex<double> v_prev = loopGain(l, w0, dt);
  for (int i = 1; i <= n; ++i) {
    const double w = i == n ? w_nyquist : w0 * std::pow(w_nyquist / w0, static_cast<double>(i) / n);
    const std::complex<double> v = loopGain(l, w, dt);
    if ((v_prev.imag() < 0.0) != (v.imag() < 0.0)) consider_phase(bisect(im, w_prev, w));
    if ((std::abs(v_prev) < 1.0) != (std::abs(v) < 1.0)) consider_gain(bisect(mag, w_prev, w));
    w_prev = w;
    v_prev = v;
  }
  consider_phase(w_nyquist);  // L(-1) is real: a crossover when it is negative
  return out;
}

TuningBounds::TuningBounds(TuningLimits limits) : limits_(limits) {
  requirePositive("min_gain_margin", limits_.min_gain_margin);
  requireNonNegative("min_phase_margin_deg", limits_.min_phase_margin_deg);
}

TuningVerdict TuningBounds::check(const ControllerConfig& c, double dt) const {
  requirePositive("dt", dt);
  c.validate();
  const bool sliding = c.algorithm == Algorithm::Smc || c.algorithm == Algorithm::Hybrid;
  const PidGains g = resolveGains(c);
  const LoopMargins m = sampledLoopMargins(c, dt);
  const std::string gains = "kp = " + number(g.kp) + ", ki = " + number(g.ki) +
                            (c.algorithm == Algorithm::CascadeSmc ? "" : ", kd = " + number(g.kd));
  const std::string part = sliding ? " (the PID part)" : c.algorithm == Algorithm::CascadeSmc ? " (the outer PI)" : "";
  // How far all gains may be scaled to meet the gain-margin floor: a bound in the parameters' units.
  const std::string scale = std::isfinite(m.gain_margin)
                                ? "; scale kp, ki, kd by at most " + number(m.gain_margin / limits_.min_gain_margin)
                                : "";
  if (!(m.spectral_radius < 1.0))
    return {false, gains + part + ": the sampled loop is unstable (spectral radius " + number(m.spectral_radius) +
                       " >= 1" + scale + "; " + where(c, dt) + ")"};
  if (m.gain_margin < limits_.min_gain_margin)
    return {false, gains + part + ": gain margin " + number(m.gain_margin) + " is below the minimum " +
                       number(limits_.min_gain_margin) + scale + " (" + where(c, dt) + ")"};
  if (m.phase_margin_deg < limits_.min_phase_margin_deg)
    return {false, gains + part + ": phase margin " + number(m.phase_margin_deg) + " deg is below the minimum " +
                       number(limits_.min_phase_margin_deg) + " deg (" + where(c, dt) + ")"};
  // Sign switching is the paper's law (eq. 29): it chatters by design at every gain, a bounded
  // cycle of amplitude ~K, not a divergence, so there is no phi to bound. The layer must be wide
  // enough that the sampled loop inside it is stable, else it chatters as well (for good).
  if (sliding && c.smc.switching == SwitchingFunction::BoundaryLayer) {
    const double bound = hybridSampledBoundaryLayerBound(c.model, g, c.smc, dt);
    if (!(c.smc.phi > bound))
      return {false, "phi = " + number(c.smc.phi) + " is below the sampled-loop bound " + number(bound) + " (" +
                         where(c, dt) + ")"};
  }
  // cascade-smc's inner law samples dsigma/dt = -(eta/phi_ca) sigma: sigma_(k+1) = (1 - eta dt / phi_ca)
  // sigma_k inside the layer, which diverges (alternating) for phi_ca <= eta dt / 2.
  if (c.algorithm == Algorithm::CascadeSmc && !(c.phi_ca > 0.5 * c.eta * dt))
    return {false, "phi_ca = " + number(c.phi_ca) + " is below the sampled inner-loop bound eta dt / 2 = " +
                       number(0.5 * c.eta * dt) + " (" + where(c, dt) + ", eta = " + number(c.eta) + ")"};
  return {};
}

}  // namespace cstr
