#pragma once
// The plant's last line of defence: a command reaches the reactor only if it is finite, within
// the input limits, for this loop and not older than the command last applied.
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "cstr/controller.hpp"

namespace cstr {

// BadSource: the writer's id is not a controller id (1..32 of [A-Za-z0-9_-]); the plant would
// quote it in its events and echo it in every measurement.
enum class CommandVerdict { Accept, NotFinite, OutOfRange, WrongLoop, Stale, BadSource };

std::string_view toString(CommandVerdict v) noexcept;  // e.g. "not-finite"

/// An actuator's slew limit: the largest change of the input from one sample to the next. It
/// bounds what any wrong command can do to the reactor in one sample, whoever sent it.
struct SlewLimit {
  double max_step = 0.0;  // [1/min per sample]; 0 = no limit
  /// The input to apply instead of `u` when `previous` is in force (u itself if within the limit).
  [[nodiscard]] double apply(double u, double previous) const noexcept {
    if (max_step <= 0.0 || std::abs(u - previous) <= max_step) return u;
    return u > previous ? previous + max_step : previous - max_step;
  }
};

class CommandGate {
 public:
  CommandGate(std::string loop_id, InputLimits limits) : loop_id_(std::move(loop_id)), limits_(limits) {
    limits_.validate();
  }
  /// answers_seq: the measurement index the command answers. Accepting records it as applied.
  CommandVerdict check(std::string_view loop_id, double u, uint64_t answers_seq) const;
  void markApplied(uint64_t answers_seq) noexcept {
    last_applied_ = answers_seq;
    has_applied_ = true;
  }
  [[nodiscard]] const InputLimits& limits() const noexcept { return limits_; }
  [[nodiscard]] const std::string& loopId() const noexcept { return loop_id_; }

 private:
  std::string loop_id_;
  InputLimits limits_;
  uint64_t last_applied_ = 0;
  bool has_applied_ = false;
};

}  // namespace cstr
