#include "cstr/model_predictive_controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "cstr/validation.hpp"

namespace cstr {

void MpcTuning::validate() const {
  requireInRange("horizon", horizon, 2, static_cast<double>(kMaxForecastPoints));
  requireInRange("prediction_step [min]", prediction_step, 0.005, 0.5);
  // A move weight > 0 makes the QP's Hessian positive definite whatever the model's gain.
  requireInRange("move_weight", move_weight, 1e-6, 1e3);
  requireInRange("input_weight", input_weight, 0.0, 1e3);
  requireInRange("terminal_weight", terminal_weight, 0.0, 1e3);
  requirePositive("slew [1/min per sample]", slew);
  requireInRange("observer_bandwidth [1/min]", observer_bandwidth, 0.5, 50.0);
  if (max_yield != 0.0 && max_yield != 1.0)
    throw ParameterError(formatRangeError("max_yield", max_yield, "0 (track the setpoint) or 1 (maximum yield)"));
}

void MpcParameters::validate() const {
  tuning.validate();
  guard.validate();
  solver.validate();
  // The model's D is absolute: a negative dilution rate has no steady state.
  requireNonNegative("u_min", guard.limits.u_min);
}

namespace {
// The members built from the parameters (guard, observers) are built from validated ones.
MpcParameters validated(MpcParameters p) {
  p.validate();
  return p;
}
}  // namespace

ModelPredictiveController::ModelPredictiveController(MpcParameters params, std::string algorithm)
    : params_(validated(params)),
      algorithm_(std::move(algorithm)),
      guard_(params_.guard),
      solver_(params_.solver),
      prediction_(params_.guard.model),
      feed_(params_.guard.model, {params_.tuning.observer_bandwidth}),
      product_(params_.guard.model, {params_.tuning.observer_bandwidth}) {}

void ModelPredictiveController::observe(const ProcessMeasurement& y, double d, double dt) {
  feed_.update(y.c_a, d, dt);
  product_.update(y.c_b, y.c_a, d, dt);
}

void ModelPredictiveController::activate(double u_in_force, double /*setpoint*/, const ProcessMeasurement& y) {
  requireMeasuredCa(y, algorithm_);
  // A fresh start (first sample, plant restart, silence): the observers start from this sample
  // as a steady state, and the plan holds the input in force, so the first move is the QP's own.
  feed_.reset();
  product_.reset();
  observe(y, u_in_force, 1.0);  // a first sample only starts the observers: dt is not used
  observed_ = true;
  u_prev_ = u_in_force;
  plan_.assign(static_cast<size_t>(params_.tuning.horizon), u_in_force);
  predicted_cb_.clear();  // nothing predicted from this start yet
  active_ = true;
}

void ModelPredictiveController::track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) {
  requirePositive("dt", dt);
  if (!active_) {
    activate(u_applied, setpoint, y);
    observed_ = false;
    return;
  }
  requireMeasuredCa(y, algorithm_);
  u_prev_ = u_applied;
  economic_target_ = std::numeric_limits<double>::quiet_NaN();  // a standby aims at nothing
  observe(y, u_applied, dt);
  plan_.assign(static_cast<size_t>(params_.tuning.horizon), u_applied);
  predicted_cb_.clear();  // a tracking law plans nothing
}

double ModelPredictiveController::update(double setpoint, const ProcessMeasurement& y, double dt) {
  requirePositive("dt", dt);
  requireMeasuredCa(y, algorithm_);
  if (!active_) activate(params_.guard.limits.clamp(params_.guard.model.d_s), setpoint, y);
  if (!observed_) observe(y, u_prev_, dt);
  observed_ = false;
  const PeakAssessment peak = guard_.assess(feed_.estimate(), setpoint, u_prev_, dt);
  // The guard's cap only: its setpoint clamp judges reachability by the C_A balance alone (the
  // nominal k's with C_Af^), which under a k1/k2 mismatch held r = 1.2 at 1.126 on a plant that
  // reaches 1.2. The reachable maximum here is the prediction's own, w^ included (solve()).
  u_prev_ = solve(setpoint, peak, dt);
  return u_prev_;
}

void ModelPredictiveController::align(double u_applied) { u_prev_ = u_applied; }

void ModelPredictiveController::reset() {
  active_ = observed_ = false;
  feed_.reset();
  product_.reset();
  plan_.clear();
  predicted_cb_.clear();
  status_ = {};
  u_prev_ = u_steady_ = 0.0;
  economic_target_ = std::numeric_limits<double>::quiet_NaN();
}

std::optional<double> ModelPredictiveController::economicTarget() const noexcept {
  if (params_.tuning.max_yield == 0.0 || !std::isfinite(economic_target_)) return std::nullopt;
  return economic_target_;
}

double ModelPredictiveController::steadyInputFor(double setpoint, double u_limit) const {
  // C_B(D) rises on the low branch [u_min, u_limit]: bisection finds its one root there.
  double lo = params_.guard.limits.u_min;
  double hi = std::max(lo, u_limit);
  if (prediction_.steadyProduct(hi) <= setpoint) return hi;
  if (prediction_.steadyProduct(lo) >= setpoint) return lo;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (prediction_.steadyProduct(mid) < setpoint ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double ModelPredictiveController::solve(double setpoint, const PeakAssessment& peak, double dt) {
  const MpcTuning& t = params_.tuning;
  const InputLimits& lim = params_.guard.limits;
  const auto n = static_cast<Eigen::Index>(t.horizon);
  const double h = t.prediction_step;
  const double step_slew = t.slew * h / dt;  // the per-sample limit over one prediction step
  prediction_.setDisturbances(feed_.estimate(), product_.disturbance());
  // A setpoint above what u_limit holds is regulated to that maximum, never past the peak; the
  // economic mode aims at that maximum whatever the setpoint.
  const double reachable = prediction_.steadyProduct(std::max(lim.u_min, peak.u_limit));
  setpoint = t.max_yield != 0.0 ? reachable : std::min(setpoint, reachable);
  economic_target_ = t.max_yield != 0.0 ? reachable : std::numeric_limits<double>::quiet_NaN();
  u_steady_ = steadyInputFor(setpoint, peak.u_limit);

  // Bounds per step: the guard's cap (descending to u_limit at its recovery rate when the plant
  // is past the peak), widened to what the slew limit can reach from u_prev: always feasible.
  Workspace& w = ws_;
  Eigen::VectorXd &lo = w.lo, &hi = w.hi, &ubar = w.ubar;
  lo.resize(n);
  hi.resize(n);
  ubar.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double reach = t.slew + static_cast<double>(j) * step_slew;
    const double cap = std::max(peak.u_limit, peak.u_cap - params_.guard.recovery_rate * h * static_cast<double>(j));
    hi[j] = std::max(std::min(lim.u_max, cap), u_prev_ - reach);
    lo[j] = std::min(std::min(lim.u_min, u_prev_ + reach), hi[j]);
    // The previous plan is the linearisation trajectory: on the grid of h > dt, shifting it by one
    // sample leaves each step's input as it was (the real-time iteration's shift).
    const double prev = static_cast<size_t>(j) < plan_.size() ? plan_[static_cast<size_t>(j)] : u_prev_;
    ubar[j] = std::clamp(prev, lo[j], hi[j]);
  }

  // Prediction along ubar from the observers' state, and G = d C_B,k / d u_j (lower triangular).
  Eigen::Vector2d x(feed_.caEstimate(), product_.cbEstimate());
  w.steps.resize(static_cast<size_t>(n));
  w.cbbar.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    auto& s = w.steps[static_cast<size_t>(k)];
    s = prediction_.step(x, ubar[k], h);
    x = s.x;
    w.cbbar[k] = x[1];
  }
  Eigen::MatrixXd& g = w.g;
  g.setZero(n, n);
  w.g_ca.resize(n);  // d C_A,N / d u_j: the terminal C_A
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::Vector2d v = w.steps[static_cast<size_t>(j)].b;
    g(j, j) = v[1];
    for (Eigen::Index k = j + 1; k < n; ++k) {
      v = w.steps[static_cast<size_t>(k)].a * v;
      g(k, j) = v[1];
    }
    w.g_ca[j] = v[0];
  }

  // Condensed Gauss-Newton QP in the absolute inputs u: C_B - r = G u + e. Products go into the
  // workspace by noalias, each on operands already evaluated: no temporary is allocated.
  w.qe = w.cbbar;  // e, then q .* e
  w.qe.noalias() -= g * ubar;
  w.qe.array() -= setpoint;
  w.q.setOnes(n);
  w.q[n - 1] = t.terminal_weight;
  w.qe.array() *= w.q.array();
  w.diff.setIdentity(n, n);  // (u_j - u_(j-1)), u_(-1) = u_prev
  for (Eigen::Index j = 1; j < n; ++j) w.diff(j, j - 1) = -1.0;
  w.anchor.setZero(n);
  w.anchor[0] = u_prev_;
  QuadraticProgram& qp = w.qp;
  w.gq = g.transpose() * w.q.asDiagonal();
  qp.h.noalias() = w.gq * g;
  qp.h.noalias() += (t.move_weight * w.diff.transpose()) * w.diff;
  qp.h.diagonal().array() += t.input_weight;
  qp.g.noalias() = g.transpose() * w.qe;
  qp.g.noalias() -= (t.move_weight * w.diff.transpose()) * w.anchor;
  qp.g.array() -= t.input_weight * u_steady_;
  // Terminal C_A at its steady value for u_s: with C_B alone at the horizon's end, a plan that
  // lowers D exploits the inverse response (the RHP zero: less D raises C_B for a while, then
  // lowers it for good) and settles short of r near the peak. C_A,N = C_A,s pins the end of the
  // plan to the steady state of r (Mayne et al. 2000, Automatica 36(6), sec. 3: terminal cost).
  const double e_ca = x[0] - w.g_ca.dot(ubar) - steadyState(prediction_.model(), u_steady_, feed_.estimate()).ca;
  qp.h.noalias() += (t.terminal_weight * w.g_ca.transpose()) * w.g_ca;
  qp.g += (t.terminal_weight * e_ca) * w.g_ca.transpose();
  qp.a.resize(2 * n, n);
  qp.a.topRows(n).setIdentity();
  qp.a.bottomRows(n) = w.diff;
  w.rate.setConstant(n, step_slew);
  w.rate[0] = t.slew;  // the first move is one sample's
  qp.lower.resize(2 * n);
  qp.upper.resize(2 * n);
  qp.lower.head(n) = lo;
  qp.lower.tail(n) = w.anchor - w.rate;
  qp.upper.head(n) = hi;
  qp.upper.tail(n) = w.anchor + w.rate;

  solver_.solve(qp, ubar, w.res);
  const QpResult& res = w.res;
  ++status_.solves;
  status_.last = res.status;
  status_.last_iterations = res.iterations;
  Eigen::VectorXd& u = w.u;
  u = res.x;
  if (res.status != QpStatus::Solved) {
    // Fallback: the previous plan, shifted (ubar), never an unconverged iterate.
    ++status_.fallbacks;
    u = ubar;
  }
  // The interior point meets the rows to 1e-9; the plant's slew check is exact, so is the clamp.
  u[0] = std::clamp(std::clamp(u[0], lo[0], hi[0]), u_prev_ - t.slew, u_prev_ + t.slew);
  plan_.assign(u.data(), u.data() + n);
  w.du = u - ubar;
  w.predicted = w.cbbar;
  w.predicted.noalias() += g * w.du;
  predicted_cb_.assign(w.predicted.data(), w.predicted.data() + n);
  predicted_step_ = h;
  return u[0];
}

void ModelPredictiveController::setParameter(std::string_view key, double value) {
  requireFinite(key, value);
  MpcParameters p = params_;
  MpcTuning& t = p.tuning;
  if (key == "horizon") {
    if (value != std::round(value))
      throw ParameterError(formatRangeError("horizon", value, "a whole number of prediction steps in [2, 60]"));
    t.horizon = static_cast<int>(std::clamp(value, -1.0, 1e6));
  } else if (key == "prediction_step") t.prediction_step = value;
  else if (key == "move_weight") t.move_weight = value;
  else if (key == "input_weight") t.input_weight = value;
  else if (key == "terminal_weight") t.terminal_weight = value;
  else if (key == "slew") t.slew = value;
  else if (key == "observer_bandwidth") t.observer_bandwidth = value;
  else if (key == "max_yield") t.max_yield = value;
  else if (key == "u_min") p.guard.limits.u_min = value;
  else if (key == "u_max") p.guard.limits.u_max = value;
  else
    throw ParameterError("unknown parameter '" + std::string(key) + "' for " + algorithm_ +
                         "; allowed: horizon, prediction_step, move_weight, input_weight, terminal_weight, slew, "
                         "observer_bandwidth, max_yield, u_min, u_max");
  p.validate();
  const bool new_bandwidth = p.tuning.observer_bandwidth != params_.tuning.observer_bandwidth;
  params_ = p;
  guard_ = PeakGuard(params_.guard);
  if (new_bandwidth) {  // start-only (the key table): the observers start again from the next sample
    feed_ = FeedObserver(params_.guard.model, {params_.tuning.observer_bandwidth});
    product_ = ProductBalanceObserver(params_.guard.model, {params_.tuning.observer_bandwidth});
  }
  // Bumpless: the next plan starts from the input in force; its first move is the slew's at most.
  if (active_) plan_.assign(static_cast<size_t>(t.horizon), u_prev_);
}

std::vector<std::pair<std::string, double>> ModelPredictiveController::parameters() const {
  const MpcTuning& t = params_.tuning;
  return {{"horizon", t.horizon},
          {"prediction_step", t.prediction_step},
          {"move_weight", t.move_weight},
          {"input_weight", t.input_weight},
          {"terminal_weight", t.terminal_weight},
          {"slew", t.slew},
          {"observer_bandwidth", t.observer_bandwidth},
          {"max_yield", t.max_yield},
          {"u_min", params_.guard.limits.u_min},
          {"u_max", params_.guard.limits.u_max}};
}

}  // namespace cstr
