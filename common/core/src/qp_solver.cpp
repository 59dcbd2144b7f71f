#include "cstr/qp_solver.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "cstr/validation.hpp"

namespace cstr {

std::string_view toString(QpStatus s) noexcept {
  switch (s) {
    case QpStatus::Solved: return "solved";
    case QpStatus::NotConverged: return "not-converged";
  }
  return "?";
}

void QuadraticProgram::validate() const {
  const auto n = g.size();
  const auto m = lower.size();
  auto dimension = [](const char* field, Eigen::Index got, Eigen::Index want) {
    if (got != want)
      throw ParameterError(std::string(field) + " has " + std::to_string(got) +
                           " entries; allowed: " + std::to_string(want));
  };
  dimension("QP h rows", h.rows(), n);
  dimension("QP h columns", h.cols(), n);
  dimension("QP a columns", a.cols(), m == 0 ? a.cols() : n);
  dimension("QP a rows", a.rows(), m);
  dimension("QP upper", upper.size(), m);
  if (!h.allFinite() || !g.allFinite() || !a.allFinite()) throw ParameterError("QP h, g and a must be finite");
  for (Eigen::Index i = 0; i < m; ++i)
    if (std::isnan(lower[i]) || std::isnan(upper[i]) || lower[i] > upper[i])
      throw ParameterError(formatRangeError("QP lower[" + std::to_string(i) + "]", lower[i],
                                            "<= upper[" + std::to_string(i) + "] = " + std::to_string(upper[i])));
}

void QpSolverSettings::validate() const {
  requireInRange("max_iterations", max_iterations, 1, 1000);
  requireInRange("tolerance", tolerance, 1e-15, 1e-3);
  requireInRange("feasibility", feasibility, 1e-15, 1e-3);
  requireInRange("polish_steps", polish_steps, 0, 1000);
}

QpSolver::QpSolver(QpSolverSettings settings) : settings_(settings) { settings_.validate(); }

namespace {

using OneSided = detail::QpRows;

// Into `o`, whose vectors keep their capacity: no allocation once a QP of this shape was seen.
void oneSided(const QuadraticProgram& qp, double relax, OneSided& o) {
  o.row_of.clear();
  o.sign_of.clear();
  o.equality.clear();
  const auto n = qp.g.size();
  for (Eigen::Index i = 0; i < qp.lower.size(); ++i) {
    const bool eq = qp.lower[i] == qp.upper[i];
    if (std::isfinite(qp.lower[i])) {
      o.row_of.push_back(i);
      o.sign_of.push_back(1.0);
      o.equality.push_back(eq);
    }
    if (std::isfinite(qp.upper[i])) {
      o.row_of.push_back(i);
      o.sign_of.push_back(-1.0);
      o.equality.push_back(eq);
    }
  }
  const auto m = static_cast<Eigen::Index>(o.row_of.size());
  o.g.resize(m, n);
  o.b.resize(m);
  o.exact.resize(m);
  for (Eigen::Index k = 0; k < m; ++k) {
    const auto i = o.row_of[k];
    o.g.row(k) = o.sign_of[k] * qp.a.row(i);
    o.exact[k] = o.sign_of[k] > 0.0 ? qp.lower[i] : -qp.upper[i];
    o.b[k] = o.exact[k] - (o.equality[k] ? relax * (1.0 + std::abs(o.exact[k])) : 0.0);
  }
}

/// The largest alpha in (0, 1] with v + alpha dv >= 0.
double stepToBoundary(const Eigen::VectorXd& v, const Eigen::VectorXd& dv) {
  double alpha = 1.0;
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (dv[i] < 0.0) alpha = std::min(alpha, -v[i] / dv[i]);
  return alpha;
}

using Iterate = detail::QpIterate;

/// MatrixBase::applyHouseholderOnTheLeft on one column (dst = (I - tau v v') dst, v = [1;
/// essential]), the same operations but for its last line, bottom -= tau * essential * tmp, whose
/// product evaluates tau * essential into a new vector: here into `scaled`.
template <typename Dst, typename Essential>
void reflectOnTheLeft(Dst&& dst, const Essential& essential, double tau, double* workspace, double* scaled) {
  if (dst.rows() == 1) {
    dst *= 1.0 - tau;
  } else if (tau != 0.0) {
    Eigen::Map<Eigen::RowVectorXd> tmp(workspace, dst.cols());
    auto bottom = dst.bottomRows(dst.rows() - 1);
    tmp.noalias() = essential.adjoint() * bottom;
    tmp += dst.row(0);
    dst.row(0) -= tau * tmp;
    Eigen::Map<Eigen::VectorXd> te(scaled, essential.size());
    te = tau * essential;
    bottom.noalias() -= te * tmp;
  }
}

/// The solution of the equality-constrained QP on the rows in `active` (G_k x = exact_k): x, and
/// each row's multiplier (0 off the active set), through the KKT system
///   [H  -G_A'] [x]   [-g]
///   [G_A  0  ] [y] = [b_A].
/// A complete orthogonal decomposition, because active rows may be linearly dependent (a box and
/// a rate row active at the same point): the KKT matrix is singular there, x is still unique.
/// In the workspace: the KKT matrix and the decomposition of this size, and the solve from the
/// decomposition's factors (z = P Z' T^-1 Q' rhs, as CompleteOrthogonalDecomposition::solve
/// computes it, the same operations in the same order) into kept vectors: Eigen's solve()
/// allocates ~30 temporaries per sample (docs/mpc.md, "Allocations per sample").
void equalityQp(const QuadraticProgram& qp, const OneSided& o, detail::QpWorkspace& ws, Eigen::VectorXd& x,
                Eigen::VectorXd& y) {
  const std::vector<Eigen::Index>& active = ws.active;
  const auto n = qp.g.size();
  const auto na = static_cast<Eigen::Index>(active.size());
  const auto s = n + na;
  const auto largest = n + o.b.size();
  if (ws.kkt.size() < largest * largest) ws.kkt.resize(largest * largest);
  if (ws.householder.size() < largest) ws.householder.resize(largest);
  if (ws.reflected.size() < largest) ws.reflected.resize(largest);
  if (ws.kkt_solves.size() < static_cast<size_t>(largest + 1)) ws.kkt_solves.resize(static_cast<size_t>(largest + 1));
  detail::QpKktSolve& k = ws.kkt_solves[static_cast<size_t>(s)];
  Eigen::Map<Eigen::MatrixXd> kkt(ws.kkt.data(), s, s);
  Eigen::VectorXd& c = k.c;  // the right-hand side, then Q' times it
  c.resize(s);
  kkt.setZero();
  kkt.topLeftCorner(n, n) = qp.h;
  c.head(n) = -qp.g;
  for (Eigen::Index j = 0; j < na; ++j) {
    kkt.block(0, n + j, n, 1) = -o.g.row(active[j]).transpose();
    kkt.block(n + j, 0, 1, n) = o.g.row(active[j]);
    c[n + j] = o.exact[active[j]];
  }
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>& cod = k.cod.compute(kkt);
  Eigen::VectorXd& t = k.t;
  t.resize(s);
  const Eigen::Index rank = cod.rank();
  if (rank == 0) {
    t.setZero();
  } else {
    // c = Q' c, reflector by reflector.
    const Eigen::MatrixXd& qr = cod.matrixQTZ();
    for (Eigen::Index r = 0; r < rank; ++r)
      reflectOnTheLeft(c.segment(r, s - r), qr.col(r).segment(r + 1, s - r - 1), cod.hCoeffs().coeff(r),
                       &ws.householder(0), ws.reflected.data());
    t.topRows(rank) =
        cod.matrixT().topLeftCorner(rank, rank).template triangularView<Eigen::Upper>().solve(c.topRows(rank));
    if (rank < s) {  // t = Z' [t_1; 0]
      t.bottomRows(s - rank).setZero();
      for (Eigen::Index r = 0; r < rank; ++r) {
        if (r != rank - 1) t.row(r).swap(t.row(rank - 1));
        t.middleRows(rank - 1, s - rank + 1)
            .applyHouseholderOnTheLeft(cod.matrixQTZ().row(r).tail(s - rank).adjoint(), cod.zCoeffs()(r),
                                       &ws.householder(0));
        if (r != rank - 1) t.row(r).swap(t.row(rank - 1));
      }
    }
  }
  // z = P t, only moved: z[perm_i] = t_i; z's head is x, its tail the active rows' multipliers.
  x.resize(n);
  y.setZero(o.b.size());
  const auto& perm = cod.colsPermutation().indices();
  for (Eigen::Index i = 0; i < s; ++i) {
    const Eigen::Index p = rank == 0 ? i : static_cast<Eigen::Index>(perm[i]);
    (p < n ? x[p] : y[active[p - n]]) = t[i];
  }
}

/// The polish: from the rows the interior point left active (lambda_i > s_i, and every equality
/// row once), a few steps of a primal active-set method (Nocedal & Wright, algorithm 16.3): drop
/// the row of the most negative multiplier, or add the most violated row, and solve again, until
/// the KKT conditions hold exactly. The interior point's tolerance leaves weakly active rows
/// ambiguous; this makes the answer the optimum itself. At most `steps` changes: bounded work.
/// Its vectors are the workspace's (ws.it the iterate it improves).
bool polish(const QuadraticProgram& qp, const OneSided& o, const QpSolverSettings& st, detail::QpWorkspace& ws,
            int steps) {
  Iterate& it = ws.it;
  std::vector<Eigen::Index>& active = ws.active;
  active.clear();
  active.reserve(static_cast<size_t>(o.b.size()));
  for (Eigen::Index k = 0; k < o.b.size(); ++k) {
    const auto uk = static_cast<size_t>(k);
    if (o.equality[uk] ? o.sign_of[uk] > 0.0 : it.lambda[k] > it.s[k]) active.push_back(k);
  }
  const double scale = 1.0 + qp.g.lpNorm<Eigen::Infinity>() + qp.h.lpNorm<Eigen::Infinity>();
  const double feasible = st.feasibility * (1.0 + (o.b.size() > 0 ? o.exact.lpNorm<Eigen::Infinity>() : 0.0));
  Eigen::VectorXd &x = ws.px, &y = ws.py, &slack = ws.slack;
  for (int step = 0; step <= steps; ++step) {
    equalityQp(qp, o, ws, x, y);
    if (!x.allFinite()) return false;
    // The most negative multiplier of an inequality row (an equality's has either sign).
    Eigen::Index drop = -1;
    double most_negative = -st.feasibility * scale;
    for (Eigen::Index k : active)
      if (!o.equality[static_cast<size_t>(k)] && y[k] < most_negative) {
        most_negative = y[k];
        drop = k;
      }
    if (drop >= 0) {
      active.erase(std::find(active.begin(), active.end(), drop));
      continue;
    }
    slack.noalias() = o.g * x;  // G x - exact, the product by noalias: no temporary
    slack -= o.exact;
    Eigen::Index add = -1;
    double most_violated = -feasible;
    for (Eigen::Index k = 0; k < slack.size(); ++k)
      if (slack[k] < most_violated && std::find(active.begin(), active.end(), k) == active.end()) {
        most_violated = slack[k];
        add = k;
      }
    if (add >= 0) {
      active.push_back(add);
      continue;
    }
    ws.hx.noalias() = qp.h * x;
    ws.gy.noalias() = o.g.transpose() * y;
    const double stationarity = (ws.hx + qp.g - ws.gy).lpNorm<Eigen::Infinity>();
    if (!(stationarity <= 1e3 * st.tolerance * scale)) return false;
    // An equality's negative multiplier belongs to its upper copy (the next row).
    for (Eigen::Index k : active)
      if (o.equality[static_cast<size_t>(k)] && y[k] < 0.0) {
        y[k + 1] = -y[k];
        y[k] = 0.0;
      }
    it.x = x;
    it.s = slack.cwiseMax(0.0);
    it.lambda = y.cwiseMax(0.0);
    return true;
  }
  return false;
}

}  // namespace

QpResult QpSolver::solve(const QuadraticProgram& qp, const Eigen::VectorXd& x0) const {
  QpResult r;
  solve(qp, x0, r);
  return r;
}

void QpSolver::solve(const QuadraticProgram& qp, const Eigen::VectorXd& x0, QpResult& r) const {
  qp.validate();
  if (x0.size() != qp.g.size())
    throw ParameterError("QP start point has " + std::to_string(x0.size()) +
                         " entries; allowed: " + std::to_string(qp.g.size()));
  detail::QpWorkspace& ws = ws_;
  oneSided(qp, settings_.feasibility, ws.rows);
  const OneSided& o = ws.rows;
  const auto m = o.b.size();
  r.status = QpStatus::NotConverged;
  r.polished = false;
  // The iterate in the workspace (x0 is copied first: it may be the caller's r.x).
  Iterate& it = ws.it;
  if (x0.allFinite()) it.x = x0;
  else it.x.setZero(qp.g.size());
  it.s.noalias() = o.g * it.x;
  it.s -= o.b;
  it.s = it.s.cwiseMax(1.0);
  it.lambda.setOnes(m);
  const double tol = settings_.tolerance;
  const double dual_scale = 1.0 + qp.g.lpNorm<Eigen::Infinity>();
  const double primal_scale = 1.0 + (m > 0 ? o.b.lpNorm<Eigen::Infinity>() : 0.0);
  bool converged = false;
  for (r.iterations = 0; r.iterations < settings_.max_iterations; ++r.iterations) {
    // Into the workspace, products by noalias: the iterations allocate nothing.
    Eigen::VectorXd& rd = ws.rd;
    Eigen::VectorXd& rp = ws.rp;
    rd.noalias() = qp.h * it.x;
    rd += qp.g;
    rd.noalias() -= o.g.transpose() * it.lambda;
    rp.noalias() = o.g * it.x;
    rp -= it.s;
    rp -= o.b;
    const double mu = m > 0 ? it.s.dot(it.lambda) / static_cast<double>(m) : 0.0;
    if (rd.lpNorm<Eigen::Infinity>() <= tol * dual_scale &&
        (m == 0 || (rp.lpNorm<Eigen::Infinity>() <= tol * primal_scale && mu <= tol))) {
      converged = true;
      break;
    }
    // Normal equations of the Newton step (N&W eq. 16.62): (H + G' S^-1 Lambda G) dx = ...
    ws.w = it.lambda.cwiseQuotient(it.s);
    ws.wg = ws.w.asDiagonal() * o.g;
    ws.normal = qp.h;
    ws.normal.noalias() += o.g.transpose() * ws.wg;
    const Eigen::LLT<Eigen::MatrixXd>& llt = ws.llt.compute(ws.normal);
    // A factorisation that fails or multipliers past 1e20 are what an infeasible problem does.
    if (llt.info() != Eigen::Success || !(mu < 1e20)) break;
    Eigen::VectorXd& dx = ws.dx;
    Eigen::VectorXd& ds = ws.ds;
    Eigen::VectorXd& dl = ws.dl;
    auto direction = [&](const Eigen::VectorXd& rc) {
      ws.scaled_m = (rc - it.lambda.cwiseProduct(rp)).cwiseQuotient(it.s);
      ws.rhs_n = -rd;
      ws.rhs_n.noalias() += o.g.transpose() * ws.scaled_m;
      dx = llt.solve(ws.rhs_n);
      ds.noalias() = o.g * dx;
      ds += rp;
      dl = (rc - it.lambda.cwiseProduct(ds)).cwiseQuotient(it.s);
    };
    ws.sl = it.s.cwiseProduct(it.lambda);
    ws.rc = -ws.sl;
    direction(ws.rc);  // predictor (affine scaling)
    const double a_aff = std::min(stepToBoundary(it.s, ds), stepToBoundary(it.lambda, dl));
    const double mu_aff = m > 0 ? (it.s + a_aff * ds).dot(it.lambda + a_aff * dl) / static_cast<double>(m) : 0.0;
    const double sigma = mu > 0.0 ? std::min(1.0, std::pow(mu_aff / mu, 3.0)) : 0.0;  // Mehrotra's centring heuristic
    ws.rc = -ws.sl - ds.cwiseProduct(dl) + Eigen::VectorXd::Constant(m, sigma * mu);  // corrector
    direction(ws.rc);
    // A fixed fraction to the boundary: tau -> 1 (N&W eq. 16.66) made mu cycle near 1e-6 on the
    // MPC's QPs, steps so close to the boundary that the iterates lost their centrality.
    const double tau = 0.99;
    const double alpha = std::min(1.0, tau * std::min(stepToBoundary(it.s, ds), stepToBoundary(it.lambda, dl)));
    it.x += alpha * dx;
    it.s += alpha * ds;
    it.lambda += alpha * dl;
  }
  r.polished = it.x.allFinite() && polish(qp, o, settings_, ws, settings_.polish_steps);
  r.status = converged || r.polished ? QpStatus::Solved : QpStatus::NotConverged;
  r.x = it.x;
  r.multipliers.setZero(qp.lower.size());
  for (Eigen::Index k = 0; k < m; ++k) r.multipliers[o.row_of[k]] += o.sign_of[k] * it.lambda[k];
}

}  // namespace cstr
