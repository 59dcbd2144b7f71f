#pragma once
// PredictionModel: the MPC's discrete-time reactor, eq. 11-12 with the estimated feed C_Af^ and
// the C_B-balance disturbance w^ (ProductBalanceObserver), one classical RK4 step per
// prediction step h with D held over it, and the exact derivative of that RK4 step (the
// variational equations carried through its four stages), which the real-time iteration needs
// to linearise along the predicted trajectory (Diehl, Bock & Schloeder 2005, SIAM J. Control
// Optim. 43(5)). RK4 is accurate here: the fastest eigenvalue, -(D + k1 + 2 k3 C_A) = -8.2 1/min
// at D = 5, gives h |lambda| = 0.41 at h = 0.05 min (RK4 is stable to 2.78).
#include <Eigen/Dense>

#include "cstr/reactor_model.hpp"

namespace cstr {

struct PredictionStep {
  Eigen::Vector2d x;  // [C_A, C_B] after the step [mol/L]
  Eigen::Matrix2d a;  // d x_next / d x
  Eigen::Vector2d b;  // d x_next / d D
};

class PredictionModel {
 public:
  explicit PredictionModel(VanDeVusseParams model);

  /// Sets the disturbances the next steps use: feed C_Af^ [mol/L], C_B-balance w^ [mol/(L min)].
  void setDisturbances(double caf, double w) noexcept {
    caf_ = caf;
    w_ = w;
  }
  /// One step of length h [min] from x with D = d held, with its sensitivities.
  [[nodiscard]] PredictionStep step(const Eigen::Vector2d& x, double d, double h) const;
  /// The steady C_B at D = d under the disturbances [mol/L] (eq. 11-12 with w added).
  [[nodiscard]] double steadyProduct(double d) const;
  [[nodiscard]] const VanDeVusseParams& model() const noexcept { return model_; }

 private:
  [[nodiscard]] Eigen::Vector2d derivatives(const Eigen::Vector2d& x, double d) const;

  VanDeVusseParams model_;
  double caf_;
  double w_ = 0.0;
};

}  // namespace cstr
