#pragma once
// ProductBalanceObserver: an additive disturbance w on the C_B balance (paper eq. 12), estimated
// from the measured C_B and C_A and the applied D, the MPC's second offset-free state beside the
// feed estimate (FeedObserver, on the C_A balance):
//   dC_B^/dt = -D C_B^ + k1 C_A - k2 C_B^ + w^ + L1 (C_B - C_B^)
//   dw^/dt   = L2 (C_B - C_B^)
// w absorbs what the C_A balance cannot explain: a wrong k1 or k2 (the benchmark's mismatch grid).
// The estimation error obeys s^2 + (D + k2 + L1) s + L2 = 0: L1 = 2 omega - D - k2, L2 = omega^2
// put both poles at -omega whatever D is (Pannocchia & Rawlings 2003: with w and C_Af^ the
// augmented model is detectable, so a controller that drives its prediction to r is offset-free).
#include "cstr/reactor_model.hpp"

namespace cstr {

struct ProductBalanceObserverRules {
  double omega = 4.0;     // observer bandwidth [1/min], as FeedObserver's: ~10x the process's 1/tau
  void validate() const;  // throws ParameterError naming the field
};

class ProductBalanceObserver {
 public:
  explicit ProductBalanceObserver(VanDeVusseParams model, ProductBalanceObserverRules rules = {});

  /// One sample: C_B and C_A measured now [mol/L], D held over the last period [1/min], dt [min].
  /// The first sample starts at the measured C_B with the w that makes it a steady state.
  void update(double cb, double ca, double d, double dt);
  [[nodiscard]] double disturbance() const noexcept { return w_; }  // w^ [mol/(L min)]
  [[nodiscard]] double cbEstimate() const noexcept { return cb_; }  // C_B^ [mol/L]
  [[nodiscard]] bool started() const noexcept { return started_; }
  void reset() noexcept { started_ = false; }

 private:
  VanDeVusseParams model_;
  ProductBalanceObserverRules rules_;
  double cb_ = 0.0;
  double w_ = 0.0;
  bool started_ = false;
};

}  // namespace cstr
