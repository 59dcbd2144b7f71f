#include "cstr/prediction_model.hpp"

namespace cstr {

PredictionModel::PredictionModel(VanDeVusseParams model) : model_(model), caf_(model.caf_s) { model_.validate(); }

Eigen::Vector2d PredictionModel::derivatives(const Eigen::Vector2d& x, double d) const {
  const ReactorState f = reactorDerivatives(model_, {x[0], x[1]}, d, caf_);
  return {f.ca, f.cb + w_};
}

PredictionStep PredictionModel::step(const Eigen::Vector2d& x, double d, double h) const {
  // Each stage k_i = f(x_i, D) with x_i = x + c_i h k_(i-1); its sensitivity to z = (x, D) is
  // dk_i = J(x_i) dx_i + f_D(x_i) e_D, dx_i = [I 0] + c_i h dk_(i-1).
  using Sens = Eigen::Matrix<double, 2, 3>;
  Sens base = Sens::Zero();
  base.leftCols<2>().setIdentity();
  auto stage = [&](const Eigen::Vector2d& xi, const Sens& dxi, Eigen::Vector2d& k, Sens& dk) {
    k = derivatives(xi, d);
    const auto j = reactorJacobian(model_, {xi[0], xi[1]}, d);
    Eigen::Matrix2d jac;
    jac << j[0], j[1], j[2], j[3];
    dk = jac * dxi;
    dk(0, 2) += caf_ - xi[0];  // d f_A / d D
    dk(1, 2) += -xi[1];        // d f_B / d D
  };
  Eigen::Vector2d k1, k2, k3, k4;
  Sens d1, d2, d3, d4;
  stage(x, base, k1, d1);
  stage(x + 0.5 * h * k1, base + 0.5 * h * d1, k2, d2);
  stage(x + 0.5 * h * k2, base + 0.5 * h * d2, k3, d3);
  stage(x + h * k3, base + h * d3, k4, d4);
  PredictionStep s;
  s.x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  const Sens sens = base + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
  s.a = sens.leftCols<2>();
  s.b = sens.col(2);
  return s;
}

double PredictionModel::steadyProduct(double d) const {
  const ReactorState x = steadyState(model_, d, caf_);  // the C_A balance does not see w
  return (model_.k1 * x.ca + w_) / (d + model_.k2);
}

}  // namespace cstr
