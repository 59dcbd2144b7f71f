#pragma once
// Model predictive controller (algorithm "mpc"), docs/mpc.md. A real-time-iteration NMPC (Diehl,
// Bock & Schloeder 2005): once per sample, one Gauss-Newton QP on the nonlinear reactor model
// linearised along the trajectory that the previous plan predicts, solved by QpSolver.
//   minimise  sum_k=1..N q_k (C_B,k - r)^2 + move_weight sum_j (u_j - u_(j-1))^2 + input_weight sum_j (u_j - u_s)^2
//             + terminal_weight (C_A,N - C_A,s)^2
//   subject to  lo_j <= u_j <= hi_j,  |u_0 - u_applied| <= slew,  |u_j - u_(j-1)| <= slew h / dt
// q_k = 1, q_N = terminal_weight; u_j is held over prediction step j of length h; u_s is the
// low-branch steady input for r, C_A,s its steady C_A. Offset-free: the prediction starts from the observers' state and
// carries their disturbances, C_Af^ (FeedObserver, C_A balance) and w^ (ProductBalanceObserver,
// C_B balance); at a steady state both make the model agree with the plant, so r is met there.
// The branch: every planned D stays left of the yield peak, under the cap of PeakGuard with the
// config's rules and the observer's C_Af^ (the rule the session applies too), and u_s is the root
// of C_B(D) = r on the low branch; so the plan never crosses to the high-D branch, and a plant
// found beyond the peak is brought back at the guard's recovery rate (docs/mpc.md, "Branch").
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "cstr/controller.hpp"
#include "cstr/feed_observer.hpp"
#include "cstr/peak_guard.hpp"
#include "cstr/prediction_model.hpp"
#include "cstr/product_balance_observer.hpp"
#include "cstr/qp_solver.hpp"

namespace cstr {

/// The MPC's tuning, each key of ControllerConfig::set (docs/mpc.md says why each default).
struct MpcTuning {
  int horizon = 30;                  // prediction steps N [-]
  double prediction_step = 0.05;     // h [min]: N h = 1.5 min, ~4 of the process's 0.4 min time constants
  double move_weight = 0.3;          // on (delta D)^2 per step [(mol/L)^2 / (1/min)^2]: move suppression
  double input_weight = 0.3;         // on (D - u_s)^2 per step: the pull to r's steady state past the RHP zero
  double terminal_weight = 5.0;      // q_N: the last step stands for the tail beyond the horizon
  double slew = 0.05;                // largest change of D per sample [1/min per sample]
  double observer_bandwidth = 16.0;  // omega of both observers [1/min]: 4x FeedObserver's default, docs/mpc.md
  // 1: the economic mode: r is the most C_B the plant holds left of the yield peak, u_limit's
  // steady C_B with the observers' C_Af^ and w^, so it moves with the feed (docs/mpc.md,
  // "Maximum yield"); the operator's setpoint is then not the target. 0: track the setpoint.
  double max_yield = 0.0;
  void validate() const;  // throws ParameterError naming the field, the value and its range
};

struct MpcParameters {
  MpcTuning tuning;
  PeakGuardRules guard;  // model, limits (the law's [u_min, u_max]), margin and recovery rate
  QpSolverSettings solver;
  void validate() const;
};

/// What the last samples' solves did: for the status a controller publishes.
struct MpcSolverStatus {
  uint64_t solves = 0;
  uint64_t fallbacks = 0;  // QPs not solved within the iteration limit: the previous plan was applied
  int last_iterations = 0;
  QpStatus last = QpStatus::Solved;
};

class ModelPredictiveController final : public Controller {
 public:
  explicit ModelPredictiveController(MpcParameters params, std::string algorithm = "mpc");

  [[nodiscard]] std::string_view algorithm() const noexcept override { return algorithm_; }
  void activate(double u_in_force, double setpoint, const ProcessMeasurement& y) override;
  double update(double setpoint, const ProcessMeasurement& y, double dt) override;
  void track(double u_applied, double setpoint, const ProcessMeasurement& y, double dt) override;
  void align(double u_applied) override;
  void reset() override;
  void setParameter(std::string_view key, double value) override;
  [[nodiscard]] std::vector<std::pair<std::string, double>> parameters() const override;
  [[nodiscard]] const InputLimits& limits() const noexcept override { return params_.guard.limits; }
  /// With max_yield = 1, what the last plan aimed at; nullopt otherwise, and in standby.
  [[nodiscard]] std::optional<double> economicTarget() const noexcept override;
  /// The last plan's predicted C_B (predictedProduct()) on its prediction step.
  [[nodiscard]] Forecast forecast() const noexcept override { return {predicted_step_, predicted_cb_}; }

  [[nodiscard]] const MpcSolverStatus& solverStatus() const noexcept { return status_; }
  /// The plan of the last update: D over each prediction step [1/min], and the C_B it predicts at
  /// the end of each step [mol/L] (the linearised prediction the QP optimised).
  [[nodiscard]] const std::vector<double>& plan() const noexcept { return plan_; }
  [[nodiscard]] const std::vector<double>& predictedProduct() const noexcept { return predicted_cb_; }
  /// The low-branch steady input for the last setpoint in force, u_s [1/min].
  [[nodiscard]] double steadyInput() const noexcept { return u_steady_; }
  [[nodiscard]] double feedEstimate() const noexcept { return feed_.estimate(); }
  [[nodiscard]] double productDisturbance() const noexcept { return product_.disturbance(); }

 private:
  void observe(const ProcessMeasurement& y, double d, double dt);
  [[nodiscard]] double steadyInputFor(double setpoint, double u_limit) const;
  [[nodiscard]] double solve(double setpoint, const PeakAssessment& peak, double dt);

  // solve()'s matrices and vectors, kept between samples: sized by the first sample of a horizon,
  // so later samples build their QP without allocating (docs/mpc.md, "Compute time").
  struct Workspace {
    Eigen::VectorXd lo, hi, ubar, cbbar, q, qe, anchor, rate, u, du, predicted;
    Eigen::MatrixXd g, gq, diff;
    Eigen::RowVectorXd g_ca;
    std::vector<PredictionStep> steps;
    QuadraticProgram qp;
    QpResult res;  // the solver writes into it: no result is allocated per sample
  };

  MpcParameters params_;
  std::string algorithm_;
  PeakGuard guard_;
  QpSolver solver_;
  PredictionModel prediction_;
  FeedObserver feed_;
  ProductBalanceObserver product_;
  std::vector<double> plan_;
  std::vector<double> predicted_cb_;
  double predicted_step_ = 0.0;  // the h predicted_cb_ was computed on (a retune may change h)
  MpcSolverStatus status_;
  Workspace ws_;
  double u_prev_ = 0.0;  // the D applied over the last period [1/min]
  double u_steady_ = 0.0;
  double economic_target_ = std::numeric_limits<double>::quiet_NaN();  // NaN: none planned
  bool active_ = false;
  bool observed_ = false;  // activate() already fed this sample to the observers
};

}  // namespace cstr
