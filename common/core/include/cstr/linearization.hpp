#pragma once
// Jacobian linearisation of the reactor at a steady state (paper eq. 13-17) and the transfer
// functions that follow from it (eq. 18-24). States x = [C_A - C_As, C_B - C_Bs], inputs
// u = [D - D_s, C_Af - C_Afs], output y = C_B - C_Bs.
#include <Eigen/Dense>

#include "cstr/reactor_model.hpp"

namespace cstr {

struct StateSpace {
  Eigen::Matrix2d A;
  Eigen::Matrix2d B;  // column 0: dilution rate, column 1: feed concentration
  Eigen::RowVector2d C;
  Eigen::RowVector2d D;
};

struct OperatingPoint {
  double d = 0.0;
  double caf = 0.0;
  ReactorState x;
};

/// The steady state at (d, caf).
OperatingPoint operatingPoint(const VanDeVusseParams& p, double d, double caf);

/// Analytic Jacobians of eq. 11-12 at op (eq. 13-17).
StateSpace linearize(const VanDeVusseParams& p, const OperatingPoint& op);

/// G(s) = (b1 s + b0) / (s^2 + a1 s + a0), eq. 18-19 (and the C_Af channel).
struct TransferFunction2 {
  double b1 = 0.0;
  double b0 = 0.0;
  double a1 = 0.0;
  double a0 = 0.0;
  [[nodiscard]] double dcGain() const { return b0 / a0; }
};

/// C (sI - A)^-1 B[:, input] + D[input] for a 2-state system.
TransferFunction2 transferFunction(const StateSpace& ss, int input);

/// Normalised second-order form with a right-half-plane zero, eq. 20-24:
///   g(s) = Kp (-beta s + 1) / (tau^2 s^2 + 2 zeta tau s + 1)
struct SecondOrderRhpZero {
  double kp = 0.0;
  double beta = 0.0;  // [min]; > 0 means a zero at +1/beta
  double tau = 0.0;   // [min]
  double zeta = 0.0;
};
SecondOrderRhpZero normalise(const TransferFunction2& g);

}  // namespace cstr
