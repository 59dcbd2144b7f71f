#pragma once
// Which controller's command the plant applies at each sample, and when it holds fail-safe.
//
// Counted in the plant's own samples, never in wall time. A host that stalls (a loaded VM whose
// vCPUs the hypervisor deschedules, seen up to 95 ms here) stalls the plant's clock with
// everyone else's, so a pause that delays everybody costs nobody the loop. A dead controller is
// different: the plant keeps publishing, and the samples it leaves unanswered are counted
// (docs/reliability.md, "Load").
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace cstr {

struct ArbiterRules {
  /// The owner is lost after this many samples without a new command from it, if another
  /// controller answers meanwhile. Below that the plant holds the owner's last command.
  uint32_t handover_samples = 3;
  /// No new command from the owner (and nobody to take over) for this many samples: fail-safe.
  uint32_t failsafe_samples = 3;
  /// Lock-step: only an answer to the sample just published counts; otherwise fail-safe at once.
  bool lockstep = false;
  void validate() const;  // throws ParameterError naming the field and its range
};

struct ArbiterDecision {
  enum class Kind {
    Starting,  // nobody has ever commanded: the caller holds its initial input
    Apply,     // a new command: apply `u`
    Hold,      // the owner's newest command is late by fewer than failsafe_samples: keep `u`
    FailSafe,  // nobody commands: the caller applies its fail-safe policy
  };
  Kind kind = Kind::Starting;
  double u = 0.0;             // Apply and Hold: the input to apply [1/min]
  std::string by;             // Apply and Hold: the controller whose command it is
  uint64_t answers_seq = 0;   // Apply and Hold: the sample that command answers
  std::string replaced;       // Apply: non-empty on a hand-over, the previous owner
  bool sanctioned = false;    // the hand-over came with a newer epoch (a swap), not a lost owner
  bool entered_failsafe = false;
  bool left_failsafe = false;
};

class PlantArbiter {
 public:
  explicit PlantArbiter(ArbiterRules rules);

  /// A command the plant's gate accepted. `active` and `epoch` are what the controller says of
  /// itself: a command that is active under a newer epoch than the owner's is a swap.
  void offer(std::string_view controller, uint64_t answers_seq, double u, uint32_t epoch, bool active);

  /// Decides the input for the interval after sample `published_seq` (the newest published).
  ArbiterDecision decide(uint64_t published_seq);

  /// Lock-step: true once the owner, or anyone when there is no owner yet, answered `seq`.
  [[nodiscard]] bool answered(uint64_t seq) const;
  [[nodiscard]] const std::string& owner() const noexcept { return owner_; }
  [[nodiscard]] bool inFailSafe() const noexcept { return failsafe_; }
  [[nodiscard]] const ArbiterRules& rules() const noexcept { return rules_; }

  /// Controllers remembered at most; a writer inventing ids evicts the longest silent one.
  static constexpr std::size_t kMaxControllers = 16;

 private:
  struct Source {
    std::string id;
    uint64_t answers_seq = 0;
    double u = 0.0;
    uint32_t epoch = 0;
    bool active = false;
    bool fresh = false;     // offered since the last decision
    uint32_t silent = 0;    // decisions since its last new command
  };
  Source* find(std::string_view id);
  const Source* find(std::string_view id) const;
  ArbiterDecision apply(Source& s, ArbiterDecision d);

  ArbiterRules rules_;
  std::vector<Source> sources_;
  std::string owner_;
  double last_u_ = 0.0;
  bool ever_applied_ = false;
  bool failsafe_ = false;
};

}  // namespace cstr
