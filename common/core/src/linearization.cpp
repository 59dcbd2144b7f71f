#include "cstr/linearization.hpp"

#include <cmath>
#include <stdexcept>

namespace cstr {

OperatingPoint operatingPoint(const VanDeVusseParams& p, double d, double caf) {
  return {d, caf, steadyState(p, d, caf)};
}

StateSpace linearize(const VanDeVusseParams& p, const OperatingPoint& op) {
  const auto j = reactorJacobian(p, op.x, op.d);
  StateSpace ss;
  ss.A << j[0], j[1], j[2], j[3];
  // d f / d D = [C_Af - C_A, -C_B]; d f / d C_Af = [D, 0]  (B11..B14 in the paper's notation)
  ss.B << op.caf - op.x.ca, op.d, -op.x.cb, 0.0;
  ss.C << 0.0, 1.0;
  ss.D << 0.0, 0.0;
  return ss;
}

TransferFunction2 transferFunction(const StateSpace& ss, int input) {
  if (input < 0 || input > 1) throw std::invalid_argument("transferFunction: input must be 0 or 1");
  // For 2x2 A: (sI - A)^-1 = adj(sI - A) / det(sI - A), det = s^2 - tr(A) s + det(A).
  const Eigen::Matrix2d& A = ss.A;
  const Eigen::Vector2d b = ss.B.col(input);
  const Eigen::RowVector2d& c = ss.C;
  const double dd = ss.D(input);
  TransferFunction2 g;
  g.a1 = -A.trace();
  g.a0 = A.determinant();
  // adj(sI - A) = s I + [[-a22, a12], [a21, -a11]]
  Eigen::Matrix2d adj0;
  adj0 << -A(1, 1), A(0, 1), A(1, 0), -A(0, 0);
  g.b1 = c.dot(b) + dd * g.a1;
  g.b0 = c * adj0 * b + dd * g.a0;
  // The s^2 term of a proper D would appear here; our D is zero for every channel.
  if (dd != 0.0) throw std::logic_error("transferFunction: non-zero feed-through D is not supported");
  return g;
}

SecondOrderRhpZero normalise(const TransferFunction2& g) {
  if (g.b0 == 0.0 || g.a0 <= 0.0) throw std::invalid_argument("normalise: needs b0 != 0 and a0 > 0");
  SecondOrderRhpZero n;
  n.kp = g.b0 / g.a0;
  n.beta = -g.b1 / g.b0;
  n.tau = std::sqrt(1.0 / g.a0);
  n.zeta = g.a1 / g.a0 / (2.0 * n.tau);
  return n;
}

}  // namespace cstr
