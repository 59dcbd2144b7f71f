#pragma once
// Which controller's command the plant applies at each sample, and when it holds fail-safe.
//
// Counted in the plant's own samples, never in wall time. A host that stalls (a loaded VM whose
// vCPUs the hypervisor deschedules, seen up to 95 ms here) stalls the plant's clock with
// everyone else's, so a pause that delays everybody costs nobody the loop. A dead controller is
// different: the plant keeps publishing, and the samples it leaves unanswered are counted
// (docs/reliability.md, "Load").
//
// It also decides who may command at all (docs/reliability.md, "Insiders"): DDS Security keeps
// strangers out, but a participant with a genuine controller certificate may still write any
// ownership strength and any controller_id. The plant applies only writers whose strength the
// supervisor's newest epoch allows, and, with security on, whose certificate names them.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace cstr {

struct ArbiterRules {
  /// The owner is lost after this many samples without a new command from it, if another
  /// controller answers meanwhile. Below that the plant holds the owner's last command. 2: the
  /// failover within 3 periods at p50 under load (docs/reliability.md, "The trade-off").
  uint32_t handover_samples = 2;
  /// No new command from the owner (and nobody to take over) for this many samples: fail-safe.
  uint32_t failsafe_samples = 3;
  /// Lock-step: only an answer to the sample just published counts; otherwise fail-safe at once.
  bool lockstep = false;
  void validate() const;  // throws ParameterError naming the field and its range
};

/// The writer of a command as DDS discovery reports it, not as the command says.
struct CommandWriter {
  std::optional<int32_t> strength;  // its ownership strength; empty: not discovered (yet)
  /// Security on: the CN of the certificate its participant authenticated with (empty: none).
  std::optional<std::string> subject;
};

/// One command as the plant's gate accepted it.
struct CommandOffer {
  std::string_view controller;  // controller_id, as the command says
  uint64_t answers_seq = 0;
  double u = 0.0;
  uint32_t epoch = 0;   // the epoch the writer believes in
  bool active = false;  // the writer thinks it is in charge
  CommandWriter writer;
};

enum class Entitlement {
  Entitled,
  /// Claims an epoch the plant has not heard from the supervisor yet: held back, quietly while
  /// the supervisor's sample may still be on its way (kQuietSamples), then refused aloud.
  AheadOfEpoch,
  Undiscovered,   // no discovery data for its writer yet: same treatment as AheadOfEpoch
  StrengthAbove,  // stronger than the epoch allows this controller: refused, alarm
  Impersonation,  // security on, and the certificate names another controller: refused, alarm
};
std::string_view toString(Entitlement e) noexcept;  // e.g. "strength-above-entitlement"

struct OfferVerdict {
  Entitlement entitlement = Entitlement::Entitled;
  bool alarm = false;            // report it: not a race the next samples resolve
  int32_t allowed_strength = 0;  // what this controller may write under the newest epoch
};

struct ArbiterDecision {
  enum class Kind {
    Starting,  // nobody has ever commanded: the caller holds its initial input
    Apply,     // a new command: apply `u`
    Hold,      // the owner's newest command is late by fewer than failsafe_samples: keep `u`
    FailSafe,  // nobody commands: the caller applies its fail-safe policy
  };
  Kind kind = Kind::Starting;
  double u = 0.0;            // Apply and Hold: the input to apply [1/min]
  std::string by;            // Apply and Hold: the controller whose command it is
  uint64_t answers_seq = 0;  // Apply and Hold: the sample that command answers
  std::string replaced;      // Apply: non-empty on a hand-over, the previous owner
  bool sanctioned = false;   // the hand-over came with a newer epoch (a swap), not a lost owner
  bool entered_failsafe = false;
  bool left_failsafe = false;
};

class PlantArbiter {
 public:
  explicit PlantArbiter(ArbiterRules rules);

  /// The supervisor's newest decision: `named` is in charge from `epoch` on. Older epochs are
  /// ignored. Kept when the supervisor dies, so what it allowed stays allowed.
  void onAuthority(uint32_t epoch, std::string named);

  /// A command the plant's gate accepted. Entitled, it competes for the loop: a command active
  /// under a newer epoch than the owner's, from the controller that epoch names, is a swap.
  OfferVerdict offer(const CommandOffer& o);

  /// The strongest ownership strength `controller` may write now (cstr/ownership_strength.hpp):
  /// named by the newest epoch E, 1000 + 2E; the owner after a failover not yet confirmed,
  /// 1000 + 2E + 1; anyone else, below the named one.
  [[nodiscard]] int32_t entitledStrength(std::string_view controller) const;

  /// Decides the input for the interval after sample `published_seq` (the newest published).
  ArbiterDecision decide(uint64_t published_seq);

  /// Lock-step: true once the owner, or anyone when there is no owner yet, answered `seq`.
  [[nodiscard]] bool answered(uint64_t seq) const;
  [[nodiscard]] const std::string& owner() const noexcept { return owner_; }
  [[nodiscard]] bool inFailSafe() const noexcept { return failsafe_; }
  [[nodiscard]] const ArbiterRules& rules() const noexcept { return rules_; }
  [[nodiscard]] uint32_t authorityEpoch() const noexcept { return epoch_; }
  [[nodiscard]] const std::string& named() const noexcept { return named_; }
  /// With security on, a writer must carry the subject of its certificate (set by the plant).
  void requireSubjects(bool on) noexcept { require_subjects_ = on; }

  /// Controllers remembered at most; a writer inventing ids evicts the longest silent one.
  static constexpr std::size_t kMaxControllers = 16;
  /// Samples a command may stay held back as AheadOfEpoch or Undiscovered before it is an alarm:
  /// the supervisor's epoch and a writer's discovery data travel apart from its commands.
  static constexpr uint32_t kQuietSamples = 50;

 private:
  struct Source {
    std::string id;
    uint64_t answers_seq = 0;
    double u = 0.0;
    uint32_t epoch = 0;
    bool active = false;
    bool fresh = false;   // offered since the last decision
    uint32_t silent = 0;  // decisions since its last new command
  };
  struct HeldBack {  // a controller whose commands are held back, and since when
    std::string id;
    uint64_t since_decision = 0;
  };
  Source* find(std::string_view id);
  const Source* find(std::string_view id) const;
  ArbiterDecision apply(Source& s, ArbiterDecision d);
  Entitlement entitlement(const CommandOffer& o) const;
  bool quietlyHeldBack(std::string_view id);

  ArbiterRules rules_;
  std::vector<Source> sources_;
  std::string owner_;
  double last_u_ = 0.0;
  bool ever_applied_ = false;
  bool failsafe_ = false;
  uint32_t epoch_ = 0;  // the supervisor's newest epoch heard (0: none yet)
  std::string named_;   // the controller it names
  bool require_subjects_ = false;
  uint64_t decisions_ = 0;
  std::vector<HeldBack> held_back_;  // bounded like sources_
};

}  // namespace cstr
