#include "cstr/sliding_mode_analysis.hpp"

#include <Eigen/Dense>
#include <limits>
#include <unsupported/Eigen/MatrixFunctions>

#include "cstr/linearization.hpp"
#include "cstr/validation.hpp"

namespace cstr {

double hybridBoundaryLayerBound(const VanDeVusseParams& p, const PidGains& g, const SlidingModeParameters& smc) {
  const double b = -linearize(p, operatingPoint(p, p.d_s, p.caf_s)).B(1, 0);  // C_Bs, eq. 17
  const double rest = 1.0 - b * g.kd;
  if (!(rest > 0.0)) return std::numeric_limits<double>::infinity();
  return b * smc.k / rest;  // eq. SM-11
}

double hybridSampledSpectralRadius(const VanDeVusseParams& p, const PidGains& g, const SlidingModeParameters& smc,
                                   double dt) {
  requirePositive("dt", dt);
  const StateSpace ss = linearize(p, operatingPoint(p, p.d_s, p.caf_s));
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  m.topLeftCorner<2, 2>() = ss.A * dt;
  m.topRightCorner<2, 1>() = ss.B.col(0) * dt;
  const Eigen::Matrix3d e = m.exp();
  const Eigen::Matrix2d phi = e.topLeftCorner<2, 2>();
  const Eigen::Vector2d gamma = e.topRightCorner<2, 1>();
  // Inside the layer u_k = (Kp + Ki dt + K c/phi) e_k + I_(k-1) + (Kd + K/phi)(e_k - e_(k-1))/dt,
  // e_k = -C x_k. State [x_k, I_(k-1), e_(k-1)].
  const double gd = g.kd + smc.k / smc.phi;
  const double gp = g.kp + g.ki * dt + smc.k * smc.c / smc.phi;
  const Eigen::RowVector2d ux = -(gp + gd / dt) * ss.C;
  Eigen::Matrix4d f = Eigen::Matrix4d::Zero();
  f.topLeftCorner<2, 2>() = phi + gamma * ux;
  f.block<2, 1>(0, 2) = gamma;
  f.block<2, 1>(0, 3) = -gamma * (gd / dt);
  f.block<1, 2>(2, 0) = -g.ki * dt * ss.C;
  f(2, 2) = 1.0;
  f.block<1, 2>(3, 0) = -ss.C;
  return f.eigenvalues().cwiseAbs().maxCoeff();
}

double hybridSampledBoundaryLayerBound(const VanDeVusseParams& p, const PidGains& g, SlidingModeParameters smc,
                                       double dt) {
  double lo = 1e-3, hi = 10.0;
  for (int i = 0; i < 60; ++i) {
    smc.phi = 0.5 * (lo + hi);
    (hybridSampledSpectralRadius(p, g, smc, dt) >= 1.0 ? lo : hi) = smc.phi;
  }
  return hi;
}

}  // namespace cstr
