// QpSolver (cstr/qp_solver.hpp) against an independent oracle, NLopt's SLSQP (libnlopt-cxx-dev,
// linked by this binary only): the same optimum to 1e-6 (relative to 1 + |x|) on 1,200 random instances of four kinds
// (general ranged rows, the MPC's box and rate rows, degenerate ones, starts far outside), each
// also checked against the KKT conditions. Then the solver's own contract: the iteration bound,
// an infeasible problem, determinism and the refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <nlopt.hpp>
#include <random>
#include <string>
#include <vector>

#include "cstr/qp_solver.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// One row of the oracle's problem as NLopt's c(x) <= 0: sign +1 the lower bound (lower - a x),
/// -1 the upper (a x - upper), 0 an equality (a x - lower = 0).
struct OracleRow {
  const QuadraticProgram* qp;
  Eigen::Index i;
  double sign;
  static double value(unsigned, const double* x, double* grad, void* data) {
    const auto& r = *static_cast<const OracleRow*>(data);
    const Eigen::Map<const Eigen::VectorXd> v(x, r.qp->g.size());
    const double ax = r.qp->a.row(r.i).dot(v);
    if (grad) Eigen::Map<Eigen::VectorXd>(grad, r.qp->g.size()) = (r.sign > 0.0 ? -1.0 : 1.0) * r.qp->a.row(r.i);
    if (r.sign > 0.0) return r.qp->lower[r.i] - ax;
    return ax - (r.sign < 0.0 ? r.qp->upper[r.i] : r.qp->lower[r.i]);
  }
};

double oracleObjective(unsigned, const double* x, double* grad, void* data) {
  const auto& p = *static_cast<const QuadraticProgram*>(data);
  const Eigen::Map<const Eigen::VectorXd> v(x, p.g.size());
  const Eigen::VectorXd hx = p.h * v;
  if (grad) Eigen::Map<Eigen::VectorXd>(grad, p.g.size()) = hx + p.g;
  return 0.5 * v.dot(hx) + p.g.dot(v);
}

/// NLopt's SLSQP on the same QP from the same start: each finite bound one inequality, each
/// lower == upper one equality.
std::vector<double> slsqp(const QuadraticProgram& qp, const Eigen::VectorXd& x0) {
  nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(qp.g.size()));
  // NOLINTNEXTLINE(cppcoreguidelines-pro-type-const-cast): NLopt's callbacks take void*
  opt.set_min_objective(oracleObjective, const_cast<QuadraticProgram*>(&qp));
  std::vector<OracleRow> rows;  // complete before any is handed to NLopt: no reallocation after
  for (Eigen::Index i = 0; i < qp.a.rows(); ++i) {
    if (qp.lower[i] == qp.upper[i]) {
      rows.push_back({&qp, i, 0.0});
      continue;
    }
    if (std::isfinite(qp.lower[i])) rows.push_back({&qp, i, 1.0});
    if (std::isfinite(qp.upper[i])) rows.push_back({&qp, i, -1.0});
  }
  for (auto& r : rows) {
    if (r.sign == 0.0) opt.add_equality_constraint(&OracleRow::value, &r, 1e-13);
    else opt.add_inequality_constraint(&OracleRow::value, &r, 1e-13);
  }
  opt.set_xtol_abs(1e-14);
  opt.set_ftol_abs(0.0);
  opt.set_maxeval(20000);
  std::vector<double> x(x0.data(), x0.data() + x0.size());
  double f = 0.0;
  try {
    opt.optimize(x, f);
  } catch (const std::exception&) {
    // roundoff_limited or SLSQP's own failure: x holds its last iterate, which the oracle judges.
    // x holds SLSQP's last iterate: the comparison judges it.
  }
  return x;
}

double violation(const QuadraticProgram& qp, const Eigen::VectorXd& x) {
  const Eigen::VectorXd ax = qp.a * x;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < ax.size(); ++i)
    worst = std::max(
        {worst, (qp.lower[i] - ax[i]) / (1.0 + std::abs(ax[i])), (ax[i] - qp.upper[i]) / (1.0 + std::abs(ax[i]))});
  return worst;
}

/// The oracle: SLSQP on the problem in z = L' x (H = L L'), where the Hessian is the identity.
/// SLSQP's quasi-Newton Hessian starts at the identity, so it is exact from the first step; on
/// H itself it stalled 1e-4 short of the optimum on ill-conditioned instances (FTOL_REACHED).
/// SLSQP also gives up on some starts (its line search): it runs from the instance's start, from
/// where it stopped, and from a feasible point the instance knows, and the best feasible answer
/// is the oracle's. The change of variables is Eigen's Cholesky factor, not QpSolver.
Eigen::VectorXd oracle(const QuadraticProgram& qp, const Eigen::VectorXd& x0, const Eigen::VectorXd& xf) {
  const auto n = qp.g.size();
  const Eigen::LLT<Eigen::MatrixXd> llt(qp.h);
  const Eigen::MatrixXd lt = llt.matrixU();  // L'
  const Eigen::MatrixXd t = lt.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(n, n));
  QuadraticProgram z = qp;
  z.h = Eigen::MatrixXd::Identity(n, n);
  z.g = t.transpose() * qp.g;
  z.a = qp.a * t;
  auto run = [&](const Eigen::VectorXd& start, bool in_z) {
    if (!in_z) {
      const std::vector<double> xs = slsqp(qp, start);
      return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(xs.data(), n));
    }
    const std::vector<double> zs = slsqp(z, lt * start);
    return Eigen::VectorXd(t * Eigen::Map<const Eigen::VectorXd>(zs.data(), n));
  };
  Eigen::VectorXd best;
  for (const bool in_z : {true, false})
    for (const Eigen::VectorXd& start : {x0, xf}) {
      Eigen::VectorXd x = run(start, in_z);
      x = run(x, in_z);
      if (violation(qp, x) > 1e-9) continue;
      if (best.size() == 0 || qp.objective(x) < qp.objective(best)) best = x;
    }
  if (best.size() == 0) return x0;
  for (int pass = 0; pass < 4; ++pass) {  // refine the best: SLSQP again from it, in z and in x
    const Eigen::VectorXd x = run(best, pass % 2 == 0);
    if (violation(qp, x) <= 1e-9 && qp.objective(x) < qp.objective(best)) best = x;
  }
  return best;
}

/// H = M M' / n + delta I: condition number up to ~1e4.
Eigen::MatrixXd randomHessian(std::mt19937_64& rng, Eigen::Index n) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Eigen::MatrixXd m(n, n);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  const double delta = std::pow(10.0, -3.0 + 3.0 * unit(rng));
  return m * m.transpose() / static_cast<double>(n) + delta * Eigen::MatrixXd::Identity(n, n);
}

Eigen::VectorXd randomVector(std::mt19937_64& rng, Eigen::Index n, double scale) {
  std::normal_distribution<double> normal(0.0, scale);
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = normal(rng);
  return v;
}

enum class Kind { General, BoxAndRate, Degenerate, FarStart };

struct Instance {
  QuadraticProgram qp;
  Eigen::VectorXd x0;
  Eigen::VectorXd feasible;  // a point every row admits (the oracle's second start)
};

/// Ranged rows around a feasible point xf: each side finite with probability 3/4.
void rangedRowsAround(std::mt19937_64& rng, QuadraticProgram& qp, const Eigen::VectorXd& xf) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Eigen::VectorXd ax = qp.a * xf;
  qp.lower.resize(qp.a.rows());
  qp.upper.resize(qp.a.rows());
  for (Eigen::Index i = 0; i < qp.a.rows(); ++i) {
    qp.lower[i] = unit(rng) < 0.75 ? ax[i] - 2.0 * unit(rng) : -kInf;
    qp.upper[i] = unit(rng) < 0.75 ? ax[i] + 2.0 * unit(rng) : kInf;
  }
}

/// The MPC's rows: box [lo, hi] on each u_j and |u_j - u_(j-1)| <= s, u_(-1) = u_prev.
Eigen::VectorXd boxAndRateRows(std::mt19937_64& rng, QuadraticProgram& qp, Eigen::Index n) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double lo = 5.0 * unit(rng) - 2.5;
  const double hi = lo + 0.5 + 3.0 * unit(rng);
  const double u_prev = lo + (hi - lo) * unit(rng);
  const double s0 = 0.01 + 0.2 * unit(rng);
  const double s = 0.05 + 0.5 * unit(rng);
  qp.a = Eigen::MatrixXd::Zero(2 * n, n);
  qp.a.topRows(n).setIdentity();
  for (Eigen::Index j = 0; j < n; ++j) {
    qp.a(n + j, j) = 1.0;
    if (j > 0) qp.a(n + j, j - 1) = -1.0;
  }
  qp.lower.resize(2 * n);
  qp.upper.resize(2 * n);
  for (Eigen::Index j = 0; j < n; ++j) {
    qp.lower[j] = lo;
    qp.upper[j] = hi;
    const double rate = j == 0 ? s0 : s;
    const double anchor = j == 0 ? u_prev : 0.0;
    qp.lower[n + j] = anchor - rate;
    qp.upper[n + j] = anchor + rate;
  }
  return Eigen::VectorXd::Constant(n, u_prev);
}

/// Degenerate: bounds through the unconstrained optimum (active with a zero multiplier), fixed
/// variables (lower == upper), and duplicated rows (linearly dependent active constraints).
Eigen::VectorXd degenerateRows(std::mt19937_64& rng, QuadraticProgram& qp, Eigen::Index n) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Eigen::VectorXd free = qp.h.llt().solve(-qp.g);
  std::vector<Eigen::RowVectorXd> rows;
  std::vector<double> lower, upper;
  Eigen::VectorXd feasible = free;  // a point every row admits
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::RowVectorXd e = Eigen::RowVectorXd::Zero(n);
    e[i] = 1.0;
    const double pick = unit(rng);
    if (pick < 0.3) {  // weakly active: the bound passes through the free optimum
      rows.push_back(e);
      lower.push_back(free[i]);
      upper.push_back(free[i] + 1.0);
    } else if (pick < 0.45) {  // fixed
      feasible[i] = free[i] + unit(rng) - 0.5;
      rows.push_back(e);
      lower.push_back(feasible[i]);
      upper.push_back(feasible[i]);
    } else if (pick < 0.7) {  // strongly active, twice (the same row repeated)
      feasible[i] = free[i] - 0.3;
      for (int k = 0; k < 2; ++k) {
        rows.push_back(e);
        lower.push_back(-kInf);
        upper.push_back(feasible[i]);
      }
    }
  }
  if (n > 1) {  // a rate row through the feasible point the box rows make
    Eigen::RowVectorXd d = Eigen::RowVectorXd::Zero(n);
    d[0] = 1.0;
    d[1] = -1.0;
    rows.push_back(d);
    lower.push_back(-kInf);
    upper.push_back(feasible[0] - feasible[1]);
  }
  const auto m = static_cast<Eigen::Index>(rows.size());
  qp.a.resize(m, n);
  qp.lower.resize(m);
  qp.upper.resize(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    qp.a.row(i) = rows[static_cast<size_t>(i)];
    qp.lower[i] = lower[static_cast<size_t>(i)];
    qp.upper[i] = upper[static_cast<size_t>(i)];
  }
  return feasible;
}

Instance makeInstance(std::mt19937_64& rng, Kind kind) {
  std::uniform_int_distribution<Eigen::Index> size(2, 40);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Eigen::Index n = size(rng);
  Instance in;
  in.qp.h = randomHessian(rng, n);
  in.qp.g = randomVector(rng, n, 3.0);
  switch (kind) {
    case Kind::General:
    case Kind::FarStart: {
      const Eigen::Index m = static_cast<Eigen::Index>(unit(rng) * 2.0 * static_cast<double>(n));
      in.qp.a.resize(m, n);
      for (Eigen::Index i = 0; i < in.qp.a.size(); ++i) in.qp.a.data()[i] = randomVector(rng, 1, 1.0)[0];
      in.feasible = randomVector(rng, n, 1.0);
      rangedRowsAround(rng, in.qp, in.feasible);
      break;
    }
    case Kind::BoxAndRate: in.feasible = boxAndRateRows(rng, in.qp, n); break;
    case Kind::Degenerate: in.feasible = degenerateRows(rng, in.qp, n); break;
  }
  // A far start is infeasible for almost every row; the others start at 0, often infeasible too.
  in.x0 = kind == Kind::FarStart ? randomVector(rng, n, 100.0) : Eigen::VectorXd::Zero(n);
  return in;
}

/// KKT of the ranged form, independent of either solver: feasibility, multiplier signs,
/// complementarity and stationarity (H x + g = A' y).
void expectKkt(const QuadraticProgram& qp, const QpResult& r, const std::string& where) {
  const Eigen::VectorXd ax = qp.a * r.x;
  const double scale = 1.0 + qp.g.lpNorm<Eigen::Infinity>();
  for (Eigen::Index i = 0; i < ax.size(); ++i) {
    const double tol = 1e-8 * (1.0 + std::abs(ax[i]));
    EXPECT_GE(ax[i], qp.lower[i] - tol) << where << " row " << i;
    EXPECT_LE(ax[i], qp.upper[i] + tol) << where << " row " << i;
    const double y = r.multipliers[i];
    if (y > 1e-7 * scale) {
      EXPECT_NEAR(ax[i], qp.lower[i], 10.0 * tol) << where << " row " << i;
    }
    if (y < -1e-7 * scale) {
      EXPECT_NEAR(ax[i], qp.upper[i], 10.0 * tol) << where << " row " << i;
    }
  }
  const Eigen::VectorXd stationarity = qp.h * r.x + qp.g - qp.a.transpose() * r.multipliers;
  EXPECT_LE(stationarity.lpNorm<Eigen::Infinity>(), 1e-7 * scale) << where;
}

TEST(QpSolver, MatchesNloptOn1200RandomInstances) {
  std::mt19937_64 rng(20261224);  // fixed: the same 1,200 instances every run
  const QpSolver solver;          // the MPC's settings: at most 40 iterations
  int most_iterations[4] = {0, 0, 0, 0};
  const Kind kinds[] = {Kind::General, Kind::BoxAndRate, Kind::Degenerate, Kind::FarStart};
  double worst = 0.0;
  int polished = 0;
  for (int k = 0; k < 1200; ++k) {
    const Kind kind = kinds[k % 4];
    const Instance in = makeInstance(rng, kind);
    const std::string where = "instance " + std::to_string(k) + " kind " + std::to_string(k % 4) + " n " +
                              std::to_string(in.qp.g.size()) + " m " + std::to_string(in.qp.a.rows());
    const QpResult ours = solver.solve(in.qp, in.x0);
    ASSERT_EQ(ours.status, QpStatus::Solved) << where << " after " << ours.iterations << " iterations";
    polished += ours.polished ? 1 : 0;
    most_iterations[k % 4] = std::max(most_iterations[k % 4], ours.iterations);
    expectKkt(in.qp, ours, where);
    const Eigen::VectorXd x = oracle(in.qp, in.x0, in.feasible);
    const double diff = (ours.x - x).lpNorm<Eigen::Infinity>() / (1.0 + x.lpNorm<Eigen::Infinity>());
    worst = std::max(worst, diff);
    EXPECT_LE(diff, 1e-6) << where << " objective ours " << in.qp.objective(ours.x) << " nlopt " << in.qp.objective(x);
    // Objective: ours no worse than NLopt's (whose point may violate a row by its 1e-13 tolerance).
    EXPECT_LE(in.qp.objective(ours.x), in.qp.objective(x) + 1e-8 * (1.0 + std::abs(in.qp.objective(x)))) << where;
  }
  std::cout << "[ qp oracle ] 1200 instances, max |x - x_nlopt|_inf / (1 + |x_nlopt|_inf) = " << worst << ", polished "
            << polished << ", most interior-point iterations (general, box+rate, degenerate, far start) "
            << most_iterations[0] << " " << most_iterations[1] << " " << most_iterations[2] << " " << most_iterations[3]
            << "\n";
}

TEST(QpSolver, UnconstrainedIsTheNewtonStep) {
  std::mt19937_64 rng(7);
  QuadraticProgram qp;
  qp.h = randomHessian(rng, 12);
  qp.g = randomVector(rng, 12, 1.0);
  qp.a.resize(0, 12);
  const QpResult r = QpSolver().solve(qp, Eigen::VectorXd::Zero(12));
  ASSERT_EQ(r.status, QpStatus::Solved);
  EXPECT_LE((r.x - qp.h.llt().solve(-qp.g)).lpNorm<Eigen::Infinity>(), 1e-12);
}

QuadraticProgram infeasible() {
  // x >= 1 and x <= 0 through two rows: no x satisfies both.
  QuadraticProgram qp;
  qp.h = Eigen::MatrixXd::Identity(1, 1);
  qp.g = Eigen::VectorXd::Zero(1);
  qp.a = Eigen::MatrixXd::Ones(2, 1);
  qp.lower = Eigen::Vector2d(1.0, -kInf);
  qp.upper = Eigen::Vector2d(kInf, 0.0);
  return qp;
}

TEST(QpSolver, AnInfeasibleProblemIsNeverReportedSolved) {
  const QpResult r = QpSolver().solve(infeasible(), Eigen::VectorXd::Zero(1));
  EXPECT_EQ(r.status, QpStatus::NotConverged);
  EXPECT_FALSE(r.polished);
  EXPECT_LE(r.iterations, QpSolverSettings{}.max_iterations);
}

TEST(QpSolver, StopsAtTheIterationLimitAndSaysSo) {
  std::mt19937_64 rng(11);
  const Instance in = makeInstance(rng, Kind::BoxAndRate);
  QpSolverSettings one;
  one.max_iterations = 1;
  const QpResult r = QpSolver(one).solve(in.qp, Eigen::VectorXd::Constant(in.qp.g.size(), 50.0));
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(r.status, QpStatus::NotConverged);
}

TEST(QpSolver, IsDeterministicToTheBit) {
  std::mt19937_64 rng(3);
  const Instance in = makeInstance(rng, Kind::General);
  const QpResult a = QpSolver().solve(in.qp, in.x0);
  const QpResult b = QpSolver().solve(in.qp, in.x0);
  ASSERT_EQ(a.x.size(), b.x.size());
  for (Eigen::Index i = 0; i < a.x.size(); ++i) EXPECT_EQ(a.x[i], b.x[i]);
  EXPECT_EQ(a.iterations, b.iterations);
}

TEST(QpSolver, RefusesInconsistentProblemsNamingTheField) {
  QuadraticProgram qp = infeasible();
  qp.lower[0] = 2.0;
  qp.upper[0] = 1.0;
  try {
    (void)QpSolver().solve(qp, Eigen::VectorXd::Zero(1));
    FAIL() << "lower > upper accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("QP lower[0] = 2"), std::string::npos) << e.what();
  }
  QpSolverSettings bad;
  bad.max_iterations = 0;
  EXPECT_THROW(QpSolver{bad}, ParameterError);
  EXPECT_THROW((void)QpSolver().solve(infeasible(), Eigen::VectorXd::Zero(3)), ParameterError);
}

}  // namespace
}  // namespace cstr
