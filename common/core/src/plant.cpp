#include "cstr/plant.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include "cstr/validation.hpp"

namespace cstr {

NonlinearReactorPlant::NonlinearReactorPlant(VanDeVusseParams params, ReactorState x0, CvodeOptions options)
    : params_(params),
      x_(x0),
      integrator_(
          2,
          [this](double, const double* y, double* ydot) {
            const auto f = reactorDerivatives(params_, {y[0], y[1]}, u_, caf_);
            ydot[0] = f.ca;
            ydot[1] = f.cb;
          },
          [this](double, const double* y, double* j) {
            const auto a = reactorJacobian(params_, {y[0], y[1]}, u_);
            for (int i = 0; i < 4; ++i) j[i] = a[static_cast<std::size_t>(i)];
          },
          options) {
  params_.validate();
  requireNonNegative("initial C_A", x0.ca);
  requireNonNegative("initial C_B", x0.cb);
}

void NonlinearReactorPlant::step(double u, double caf, double dt) {
  requireNonNegative("dilution rate D", u);
  requireNonNegative("feed concentration C_Af", caf);
  requirePositive("dt", dt);
  if (u != u_ || caf != caf_) {
    // A new ZOH value is a discontinuity of the right-hand side: restart the multistep history.
    u_ = u;
    caf_ = caf;
    const double y0[2] = {x_.ca, x_.cb};
    integrator_.reset(t_, y0);
  }
  double y[2];
  integrator_.integrateTo(t_ + dt, y);
  t_ += dt;
  x_ = {y[0], y[1]};
}

LinearPlant::LinearPlant(StateSpace ss, Eigen::Vector2d x0) : ss_(std::move(ss)), x_(std::move(x0)) {}

void LinearPlant::discretise(double dt) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m.topLeftCorner<2, 2>() = ss_.A * dt;
  m.topRightCorner<2, 2>() = ss_.B * dt;
  const Eigen::Matrix4d e = m.exp();
  phi_ = e.topLeftCorner<2, 2>();
  gamma_ = e.topRightCorner<2, 2>();
  dt_ = dt;
}

void LinearPlant::step(double u, double caf_deviation, double dt) {
  requireFinite("input deviation u", u);
  requireFinite("C_Af deviation", caf_deviation);
  requirePositive("dt", dt);
  if (dt != dt_) discretise(dt);
  x_ = phi_ * x_ + gamma_ * Eigen::Vector2d(u, caf_deviation);
  t_ += dt;
}

}  // namespace cstr
