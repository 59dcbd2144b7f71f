#include "cstr/command_gate.hpp"

#include <cmath>

namespace cstr {

std::string_view toString(CommandVerdict v) noexcept {
  switch (v) {
    case CommandVerdict::Accept: return "accept";
    case CommandVerdict::NotFinite: return "not-finite";
    case CommandVerdict::OutOfRange: return "out-of-range";
    case CommandVerdict::WrongLoop: return "wrong-loop";
    case CommandVerdict::Stale: return "stale";
    case CommandVerdict::BadSource: return "bad-source";
  }
  return "?";
}

CommandVerdict CommandGate::check(std::string_view loop_id, double u, uint64_t answers_seq) const {
  if (loop_id != loop_id_) return CommandVerdict::WrongLoop;
  if (!std::isfinite(u)) return CommandVerdict::NotFinite;
  if (u < limits_.u_min || u > limits_.u_max) return CommandVerdict::OutOfRange;
  // Equal is allowed: after a swap the new owner may answer the same sample as the old one.
  if (has_applied_ && answers_seq < last_applied_) return CommandVerdict::Stale;
  return CommandVerdict::Accept;
}

}  // namespace cstr
