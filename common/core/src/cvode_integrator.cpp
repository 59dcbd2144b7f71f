#include "cstr/cvode_integrator.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>
#include <cstdlib>
#include <memory>

#include "cstr/validation.hpp"

namespace cstr {

namespace {
// CVodeGetReturnFlagName returns a malloc'd string that the caller must free.
std::string returnFlagName(int flag) {
  if (flag >= 0) return "no solver flag";
  const std::unique_ptr<char, decltype(&std::free)> name(CVodeGetReturnFlagName(flag), &std::free);
  return name ? std::string(name.get()) : "unknown flag";
}
}  // namespace

CvodeError::CvodeError(const std::string& call, int flag)
    : std::runtime_error(call + " failed with flag " + std::to_string(flag) + " (" + returnFlagName(flag) + ")"),
      flag_(flag) {}

void CvodeOptions::validate() const {
  requirePositive("rtol", rtol);
  requirePositive("atol", atol);
  if (max_steps <= 0) throw ParameterError(formatRangeError("max_steps", static_cast<double>(max_steps), "> 0"));
}

namespace {
void check(int flag, const char* call) {
  if (flag < 0) throw CvodeError(call, flag);
}
template <class T>
T* checkPtr(T* p, const char* call) {
  if (p == nullptr) throw CvodeError(call, -1);
  return p;
}

// One small owner per SUNDIALS handle; declared in creation order inside Impl.
struct ContextOwner {
  SUNContext ctx = nullptr;
  ContextOwner() { check(SUNContext_Create(nullptr, &ctx), "SUNContext_Create"); }
  ~ContextOwner() { SUNContext_Free(&ctx); }
  ContextOwner(const ContextOwner&) = delete;
  ContextOwner& operator=(const ContextOwner&) = delete;
};
struct VectorOwner {
  N_Vector v = nullptr;
  VectorOwner(std::size_t n, SUNContext ctx)
      : v(checkPtr(N_VNew_Serial(static_cast<sunindextype>(n), ctx), "N_VNew_Serial")) {}
  ~VectorOwner() { N_VDestroy(v); }
  VectorOwner(const VectorOwner&) = delete;
  VectorOwner& operator=(const VectorOwner&) = delete;
};
struct MatrixOwner {
  SUNMatrix m = nullptr;
  MatrixOwner(std::size_t n, SUNContext ctx)
      : m(checkPtr(SUNDenseMatrix(static_cast<sunindextype>(n), static_cast<sunindextype>(n), ctx), "SUNDenseMatrix")) {
  }
  ~MatrixOwner() { SUNMatDestroy(m); }
  MatrixOwner(const MatrixOwner&) = delete;
  MatrixOwner& operator=(const MatrixOwner&) = delete;
};
struct LinearSolverOwner {
  SUNLinearSolver ls = nullptr;
  LinearSolverOwner(N_Vector y, SUNMatrix a, SUNContext ctx)
      : ls(checkPtr(SUNLinSol_Dense(y, a, ctx), "SUNLinSol_Dense")) {}
  ~LinearSolverOwner() { SUNLinSolFree(ls); }
  LinearSolverOwner(const LinearSolverOwner&) = delete;
  LinearSolverOwner& operator=(const LinearSolverOwner&) = delete;
};
struct SolverOwner {
  void* mem = nullptr;
  SolverOwner(bool stiff, SUNContext ctx) : mem(checkPtr(CVodeCreate(stiff ? CV_BDF : CV_ADAMS, ctx), "CVodeCreate")) {}
  ~SolverOwner() { CVodeFree(&mem); }
  SolverOwner(const SolverOwner&) = delete;
  SolverOwner& operator=(const SolverOwner&) = delete;
};
}  // namespace

struct CvodeIntegrator::Impl {
  std::size_t n;
  Rhs rhs;
  Jacobian jac;
  CvodeOptions options;
  ContextOwner context;
  VectorOwner y;
  MatrixOwner matrix;
  LinearSolverOwner solver;
  SolverOwner cvode;
  double t = 0.0;
  long reinits = 0;

  Impl(std::size_t n_, Rhs r, Jacobian j, CvodeOptions o)
      : n(n_),
        rhs(std::move(r)),
        jac(std::move(j)),
        options(o),
        y(n, context.ctx),
        matrix(n, context.ctx),
        solver(y.v, matrix.m, context.ctx),
        cvode(options.stiff, context.ctx) {
    for (std::size_t i = 0; i < n; ++i) NV_Ith_S(y.v, i) = 0.0;
    check(CVodeInit(cvode.mem, &Impl::rhsThunk, 0.0, y.v), "CVodeInit");
    check(CVodeSetUserData(cvode.mem, this), "CVodeSetUserData");
    // Keep CVODE's own message for the exception instead of printing it to stderr.
    check(CVodeSetErrHandlerFn(cvode.mem, &Impl::errorThunk, this), "CVodeSetErrHandlerFn");
    check(CVodeSStolerances(cvode.mem, options.rtol, options.atol), "CVodeSStolerances");
    check(CVodeSetMaxNumSteps(cvode.mem, options.max_steps), "CVodeSetMaxNumSteps");
    check(CVodeSetLinearSolver(cvode.mem, solver.ls, matrix.m), "CVodeSetLinearSolver");
    if (jac) check(CVodeSetJacFn(cvode.mem, &Impl::jacThunk), "CVodeSetJacFn");
  }

  std::string last_error;
  static void errorThunk(int, const char*, const char* function, char* msg, void* user) {
    static_cast<Impl*>(user)->last_error = std::string(function) + ": " + msg;
  }
  void checkSolver(int flag, const char* call) {
    if (flag < 0) {
      const std::string detail = last_error;
      last_error.clear();
      throw CvodeError(std::string(call) + (detail.empty() ? "" : " [" + detail + "]"), flag);
    }
  }

  static int rhsThunk(sunrealtype t, N_Vector yv, N_Vector ydot, void* user) {
    auto* self = static_cast<Impl*>(user);
    try {
      self->rhs(t, N_VGetArrayPointer(yv), N_VGetArrayPointer(ydot));
    } catch (...) {
      return -1;  // unrecoverable: CVODE returns CV_RHSFUNC_FAIL, which we turn into an exception
    }
    return 0;
  }
  static int jacThunk(sunrealtype t, N_Vector yv, N_Vector, SUNMatrix j, void* user, N_Vector, N_Vector, N_Vector) {
    auto* self = static_cast<Impl*>(user);
    const std::size_t n = self->n;
    double buf[16];
    std::unique_ptr<double[]> heap;
    double* rows = buf;
    if (n * n > 16) {
      heap = std::make_unique<double[]>(n * n);
      rows = heap.get();
    }
    try {
      self->jac(t, N_VGetArrayPointer(yv), rows);
    } catch (...) {
      return -1;
    }
    for (std::size_t r = 0; r < n; ++r)
      for (std::size_t c = 0; c < n; ++c)
        SM_ELEMENT_D(j, static_cast<sunindextype>(r), static_cast<sunindextype>(c)) = rows[r * n + c];
    return 0;
  }
};

CvodeIntegrator::CvodeIntegrator(std::size_t n, Rhs rhs, Jacobian jac, CvodeOptions options) {
  if (n == 0) throw ParameterError("CvodeIntegrator: n = 0, must be >= 1");
  if (!rhs) throw ParameterError("CvodeIntegrator: no right-hand side given");
  options.validate();
  impl_ = std::make_unique<Impl>(n, std::move(rhs), std::move(jac), options);
}

CvodeIntegrator::~CvodeIntegrator() = default;
CvodeIntegrator::CvodeIntegrator(CvodeIntegrator&&) noexcept = default;
CvodeIntegrator& CvodeIntegrator::operator=(CvodeIntegrator&&) noexcept = default;

void CvodeIntegrator::reset(double t0, const double* y0) {
  for (std::size_t i = 0; i < impl_->n; ++i) {
    requireFinite("initial state", y0[i]);
    NV_Ith_S(impl_->y.v, i) = y0[i];
  }
  check(CVodeReInit(impl_->cvode.mem, t0, impl_->y.v), "CVodeReInit");
  impl_->t = t0;
  ++impl_->reinits;
}

void CvodeIntegrator::integrateTo(double t_out, double* y_out) {
  if (!(t_out > impl_->t)) {
    for (std::size_t i = 0; i < impl_->n; ++i) y_out[i] = NV_Ith_S(impl_->y.v, i);
    return;
  }
  // The stop time keeps CVODE from stepping past the sample into the next ZOH interval.
  check(CVodeSetStopTime(impl_->cvode.mem, t_out), "CVodeSetStopTime");
  sunrealtype t_ret = impl_->t;
  impl_->checkSolver(CVode(impl_->cvode.mem, t_out, impl_->y.v, &t_ret, CV_NORMAL), "CVode");
  impl_->t = t_ret;
  for (std::size_t i = 0; i < impl_->n; ++i) y_out[i] = NV_Ith_S(impl_->y.v, i);
}

double CvodeIntegrator::time() const noexcept { return impl_->t; }
std::size_t CvodeIntegrator::size() const noexcept { return impl_->n; }

CvodeStats CvodeIntegrator::stats() const {
  CvodeStats s;
  check(CVodeGetNumSteps(impl_->cvode.mem, &s.steps), "CVodeGetNumSteps");
  check(CVodeGetNumRhsEvals(impl_->cvode.mem, &s.rhs_evals), "CVodeGetNumRhsEvals");
  check(CVodeGetNumJacEvals(impl_->cvode.mem, &s.jac_evals), "CVodeGetNumJacEvals");
  s.reinits = impl_->reinits;
  return s;
}

}  // namespace cstr
