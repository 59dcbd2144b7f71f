#pragma once
// Plants a closed loop can drive: the nonlinear reactor integrated by CVODE, and the linearised
// reactor (deviation variables) discretised exactly. Both hold their inputs constant over a
// sample (zero-order hold), as a sampled controller does.
#include <Eigen/Dense>

#include "cstr/cvode_integrator.hpp"
#include "cstr/linearization.hpp"
#include "cstr/reactor_model.hpp"

namespace cstr {

class Plant {
 public:
  virtual ~Plant() = default;
  Plant() = default;
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;
  /// The controlled output C_B (absolute, or deviation for the linear plant).
  [[nodiscard]] virtual double output() const = 0;
  /// Advance one sample of length dt [min] with input u and feed concentration caf held constant.
  virtual void step(double u, double caf, double dt) = 0;
  [[nodiscard]] virtual double time() const = 0;
  [[nodiscard]] virtual ReactorState state() const = 0;
};

class NonlinearReactorPlant final : public Plant {
  // Not movable: the integrator's right-hand side refers to this object.
 public:
  NonlinearReactorPlant(VanDeVusseParams params, ReactorState x0, CvodeOptions options = {});
  [[nodiscard]] double output() const override { return x_.cb; }
  /// Throws ParameterError for a non-finite or negative u or caf: nothing unphysical is integrated.
  void step(double u, double caf, double dt) override;
  [[nodiscard]] double time() const override { return t_; }
  [[nodiscard]] ReactorState state() const override { return x_; }
  [[nodiscard]] CvodeStats stats() const { return integrator_.stats(); }
  /// Continue from state x (after a failed step): the next step() restarts the integrator.
  void restart(ReactorState x) {
    x_ = x;
    u_ = -1.0;
  }
  [[nodiscard]] const VanDeVusseParams& params() const { return params_; }

 private:
  VanDeVusseParams params_;
  ReactorState x_;
  double t_ = 0.0;
  double u_ = -1.0;  // input of the running ZOH interval (-1: none yet, forces a restart)
  double caf_ = -1.0;
  CvodeIntegrator integrator_;
};

/// x+ = Phi x + Gamma [u; d_caf], y = C x, with Phi = exp(A dt) and Gamma from the augmented
/// matrix exponential: exact for piecewise-constant inputs. u and caf are deviations here.
class LinearPlant final : public Plant {
 public:
  explicit LinearPlant(StateSpace ss, Eigen::Vector2d x0 = Eigen::Vector2d::Zero());
  [[nodiscard]] double output() const override { return ss_.C * x_; }
  void step(double u, double caf_deviation, double dt) override;
  [[nodiscard]] double time() const override { return t_; }
  [[nodiscard]] ReactorState state() const override { return {x_(0), x_(1)}; }

 private:
  void discretise(double dt);
  StateSpace ss_;
  Eigen::Vector2d x_;
  double t_ = 0.0;
  double dt_ = -1.0;
  Eigen::Matrix2d phi_;
  Eigen::Matrix2d gamma_;
};

}  // namespace cstr
