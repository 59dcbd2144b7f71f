#pragma once
// The plant's last line of defence: a command reaches the reactor only if it is finite, within
// the input limits, for this loop and not older than the command last applied.
#include <cstdint>
#include <string>
#include <string_view>

#include "cstr/controller.hpp"

namespace cstr {

// BadSource: the writer's id is not a controller id (1..32 of [A-Za-z0-9_-]); the plant would
// quote it in its events and echo it in every measurement.
enum class CommandVerdict { Accept, NotFinite, OutOfRange, WrongLoop, Stale, BadSource };

std::string_view toString(CommandVerdict v) noexcept;  // e.g. "not-finite"

class CommandGate {
 public:
  CommandGate(std::string loop_id, InputLimits limits) : loop_id_(std::move(loop_id)), limits_(limits) {
    limits_.validate();
  }
  /// answers_seq: the measurement index the command answers. Accepting records it as applied.
  CommandVerdict check(std::string_view loop_id, double u, uint64_t answers_seq) const;
  void markApplied(uint64_t answers_seq) noexcept { last_applied_ = answers_seq; has_applied_ = true; }
  [[nodiscard]] const InputLimits& limits() const noexcept { return limits_; }
  [[nodiscard]] const std::string& loopId() const noexcept { return loop_id_; }

 private:
  std::string loop_id_;
  InputLimits limits_;
  uint64_t last_applied_ = 0;
  bool has_applied_ = false;
};

}  // namespace cstr
