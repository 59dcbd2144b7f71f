#pragma once
// Move-only RAII owner of one CVODE problem (SUNDIALS 6.4). Members are declared in creation
// order (context, vector, matrix, linear solver, solver memory) so destruction runs in reverse,
// as the SUNDIALS examples free them. Every failing call throws CvodeError naming the call and flag.
#include <cstddef>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

namespace cstr {

class CvodeError : public std::runtime_error {
 public:
  CvodeError(const std::string& call, int flag);
  [[nodiscard]] int flag() const noexcept { return flag_; }

 private:
  int flag_;
};

struct CvodeOptions {
  double rtol = 1e-8;
  double atol = 1e-10;
  long max_steps = 10000;  // per integrateTo() call
  bool stiff = true;       // BDF (true) or Adams-Moulton; both with the dense Newton solver
  void validate() const;
};

struct CvodeStats {
  long steps = 0;
  long rhs_evals = 0;
  long jac_evals = 0;
  long reinits = 0;
};

class CvodeIntegrator {
 public:
  /// f(t, y, ydot) and optional dense Jacobian jac(t, y, J) with J row-major n x n.
  using Rhs = std::function<void(double t, const double* y, double* ydot)>;
  using Jacobian = std::function<void(double t, const double* y, double* jac_row_major)>;

  CvodeIntegrator(std::size_t n, Rhs rhs, Jacobian jac = {}, CvodeOptions options = {});
  ~CvodeIntegrator();
  CvodeIntegrator(CvodeIntegrator&&) noexcept;
  CvodeIntegrator& operator=(CvodeIntegrator&&) noexcept;
  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;

  /// Restart at (t0, y0): needed after any discontinuity of the right-hand side (a new ZOH input).
  void reset(double t0, const double* y0);
  /// Integrate from the current time to t_out without stepping past it; writes y(t_out).
  void integrateTo(double t_out, double* y_out);
  [[nodiscard]] double time() const noexcept;
  [[nodiscard]] std::size_t size() const noexcept;
  [[nodiscard]] CvodeStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cstr
