#include "cstr/pairing_watch.hpp"

#include <algorithm>

#include "cstr/validation.hpp"

namespace cstr {

void PairingRules::validate() const {
  requireInRange("grace_s", grace_s, 0.1, 3600.0);
  requireInRange("max_grace_s", max_grace_s, 0.1, 86400.0);
}

PairingWatch::PairingWatch(PairingRules rules) : rules_(rules), grace_s_(rules.grace_s) { rules_.validate(); }

bool PairingWatch::update(double now_s, bool peer_heard, bool paired) {
  if (!peer_heard || paired) {
    one_way_since_s_.reset();
    if (paired) grace_s_ = rules_.grace_s;  // held: a later loss waits the first grace again
    return false;
  }
  if (!one_way_since_s_) one_way_since_s_ = now_s;
  return now_s - *one_way_since_s_ >= grace_s_;
}

void PairingWatch::rejoined() {
  ++rejoins_;
  one_way_since_s_.reset();
  grace_s_ = std::min(2.0 * grace_s_, std::max(rules_.max_grace_s, rules_.grace_s));
}

double PairingWatch::oneWayFor(double now_s) const noexcept {
  return one_way_since_s_ ? now_s - *one_way_since_s_ : 0.0;
}

}  // namespace cstr
