#pragma once
// A small dense convex QP solver for the MPC's problem (a few dozen variables, box and rate rows):
//   minimise 1/2 x' H x + g' x   subject to   lower <= A x <= upper   (H symmetric positive definite)
// Mehrotra's predictor-corrector primal-dual interior point (Nocedal & Wright, Numerical
// Optimization, 2nd ed., algorithm 16.4), which starts from any x (feasible or not), followed by
// an active-set polish: the equality-constrained QP on the rows the interior point found active,
// corrected by a few active-set steps and kept only if it satisfies the KKT conditions (OSQP's
// polish, Stellato et al. 2020, sec. 4.2; N&W algorithm 16.3).
// Deterministic: a fixed iteration limit, no clock, the same floating-point operations for the
// same data, so the historian's re-execution reproduces every answer bit for bit.
#include <Eigen/Dense>
#include <string_view>
#include <vector>

namespace cstr {

struct QuadraticProgram {
  Eigen::MatrixXd h;      // n x n, symmetric positive definite
  Eigen::VectorXd g;      // n
  Eigen::MatrixXd a;      // m x n constraint rows
  Eigen::VectorXd lower;  // m, -infinity where a row has no lower bound
  Eigen::VectorXd upper;  // m, +infinity where a row has no upper bound
  /// Throws ParameterError naming the first inconsistent dimension or bound (lower > upper, NaN).
  void validate() const;
  [[nodiscard]] double objective(const Eigen::VectorXd& x) const { return 0.5 * x.dot(h * x) + g.dot(x); }
};

struct QpSolverSettings {
  int max_iterations = 40;    // interior-point iterations; the bound on a sample's compute time
  double tolerance = 1e-10;   // on the scaled KKT residuals and the complementarity gap
  double feasibility = 1e-9;  // constraint violation accepted from the polish
  int polish_steps = 8;       // active-set changes the polish may make after the interior point
  void validate() const;      // throws ParameterError naming the field and its range
};

enum class QpStatus {
  Solved,        // KKT conditions met to the tolerance
  NotConverged,  // the iteration limit came first (or the rows admit no x): x is not to be applied
};
std::string_view toString(QpStatus s) noexcept;  // "solved", "not-converged"

struct QpResult {
  QpStatus status = QpStatus::NotConverged;
  Eigen::VectorXd x;
  Eigen::VectorXd multipliers;  // m, > 0 at an active lower bound, < 0 at an active upper bound
  int iterations = 0;
  bool polished = false;  // x came from the active-set polish
};

namespace detail {
/// The ranged rows as one-sided rows G x >= b; row_of / sign_of map each back to its ranged row.
/// An equality row (lower == upper) has no interior, where the interior point stalls: its two
/// copies are relaxed by the feasibility tolerance and the polish restores it exactly from `exact`.
struct QpRows {
  Eigen::MatrixXd g;
  Eigen::VectorXd b;
  Eigen::VectorXd exact;
  std::vector<Eigen::Index> row_of;
  std::vector<double> sign_of;
  std::vector<bool> equality;
};
/// The interior point's iterate (slacks s and multipliers lambda of the one-sided rows).
struct QpIterate {
  Eigen::VectorXd x, s, lambda;
};
/// The polish's KKT solve for one size n + active rows. Eigen's decomposition reallocates whenever
/// its size changes, so each size keeps its own: allocated the first time that size is solved.
struct QpKktSolve {
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
  Eigen::VectorXd c, t;  // Q' rhs, and the solution before the column permutation
};
/// What a solve computes, kept between solves: sized by the first QP of a shape (the polish: by
/// each active-set size once), so the next solves allocate nothing (docs/mpc.md, "Allocations
/// per sample").
struct QpWorkspace {
  QpRows rows;
  QpIterate it;
  Eigen::VectorXd rd, rp, w, sl, rc, dx, ds, dl, rhs_n, scaled_m;
  Eigen::MatrixXd wg, normal;
  Eigen::LLT<Eigen::MatrixXd> llt;
  // The polish: its active rows, iterate and residuals, the KKT matrix (the top-left s x s of a
  // buffer of the largest size, column-major) and the decompositions indexed by s.
  std::vector<Eigen::Index> active;
  Eigen::VectorXd px, py, slack, hx, gy, kkt, householder, reflected;
  std::vector<QpKktSolve> kkt_solves;
};
}  // namespace detail

class QpSolver {
 public:
  explicit QpSolver(QpSolverSettings settings = {});
  /// Solves `qp` from the start point `x0` (any point; the warm start of a receding horizon).
  [[nodiscard]] QpResult solve(const QuadraticProgram& qp, const Eigen::VectorXd& x0) const;
  /// The same into `out`, whose vectors keep their capacity: a control loop's solves of one shape
  /// allocate nothing once each active-set size was seen (the by-value solve() wraps this one).
  void solve(const QuadraticProgram& qp, const Eigen::VectorXd& x0, QpResult& out) const;
  [[nodiscard]] const QpSolverSettings& settings() const noexcept { return settings_; }

 private:
  QpSolverSettings settings_;
  // Scratch only, no result lives in it; so solve() stays const. One solver per controller: a
  // solver is not for solves on several threads at once.
  mutable detail::QpWorkspace ws_;
};

}  // namespace cstr
