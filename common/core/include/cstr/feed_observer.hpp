#pragma once
// FeedObserver: the unmeasured feed concentration C_Af estimated from the measured C_A and the
// applied D, by a disturbance observer on the C_A balance (paper eq. 11) with C_Af as a
// constant-disturbance state:
//   dC_A^/dt  = D (C_Af^ - C_A^) - k1 C_A^ - k3 C_A^2 + L1 (C_A - C_A^)
//   dC_Af^/dt = L2 (C_A - C_A^)
// The estimation error obeys s^2 + (a + L1) s + L2 D = 0 with a = D + k1 + 2 k3 C_A; L1 and L2
// are set every sample so that both poles sit at -omega (critically damped) whatever D is.
// C_Af is unobservable through C_A when D = 0 (no feed): below d_floor the estimate is frozen.
#include "cstr/reactor_model.hpp"

namespace cstr {

struct FeedObserverRules {
  double omega = 4.0;     // observer bandwidth [1/min]: ~10x faster than the process (tau ~ 0.4 min)
  double d_floor = 0.05;  // [1/min] below this D the feed is not observable: hold the estimate
  void validate() const;  // throws ParameterError naming the field
};

class FeedObserver {
 public:
  explicit FeedObserver(VanDeVusseParams model, FeedObserverRules rules = {});

  /// One sample: C_A measured now [mol/L], D held over the last period [1/min], dt [min].
  /// The first sample starts the estimate at the C_A balance's steady state.
  double update(double ca, double d, double dt);
  [[nodiscard]] double estimate() const noexcept { return caf_; }
  [[nodiscard]] double caEstimate() const noexcept { return ca_; }  // C_A^ [mol/L], the filtered C_A
  [[nodiscard]] bool started() const noexcept { return started_; }
  void reset() noexcept { started_ = false; }

 private:
  VanDeVusseParams model_;
  FeedObserverRules rules_;
  double ca_ = 0.0;
  double caf_ = 0.0;
  bool started_ = false;
};

}  // namespace cstr
