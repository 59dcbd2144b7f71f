#pragma once
// A peer that we hear but that does not hear us: the controller receives the plant's
// measurements, yet its command writer has never matched the plant's command reader. Secured,
// Fast DDS 2.9.1 now and then never completes the key exchange of such a pair, and no retry of
// its own mends it; a new participant does (docs/reliability.md, "A key exchange that never
// completes"). This decides when to make it: the one-way pairing has lasted `grace`; after each
// rejoin the next waits twice as long, up to `max_grace`, and a pairing that holds resets it.
// Pure: the caller supplies the time (seconds on any monotonic clock).
#include <optional>

namespace cstr {

struct PairingRules {
  double grace_s = 8.0;       // one-way this long: the pairing is lost, not late
  double max_grace_s = 60.0;  // the longest wait after repeated rejoins (never below grace_s)
  void validate() const;      // ParameterError naming the field out of its range
};

class PairingWatch {
 public:
  explicit PairingWatch(PairingRules rules = {});
  /// At now_s: is the peer heard, and does our endpoint match its counterpart? True when the
  /// participant is to be made anew (then call rejoined()).
  bool update(double now_s, bool peer_heard, bool paired);
  /// The participant was made anew: the next verdict waits the doubled grace.
  void rejoined();
  [[nodiscard]] double oneWayFor(double now_s) const noexcept;  // 0 unless heard and not paired
  [[nodiscard]] double grace() const noexcept { return grace_s_; }
  [[nodiscard]] int rejoins() const noexcept { return rejoins_; }

 private:
  PairingRules rules_;
  double grace_s_;
  std::optional<double> one_way_since_s_;
  int rejoins_ = 0;
};

}  // namespace cstr
