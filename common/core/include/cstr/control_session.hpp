#pragma once
// ControlSession: one loop's controller over the plant's sample stream. The one place that
// decides, per sample, whether to (re-)activate the law, align it on the applied input, update
// it, command, and which role the controller holds (OwnershipPolicy). cstr-controller feeds it
// the live measurements and publishes what it answers; the historian's re-execution feeds it the
// recorded ones and compares what it answers with the recorded commands, so the audit's claim
// "explained by the declared algorithm" is a claim about this code. No DDS.
// cstr-sim's studies (runClosedLoop) drive it too, so that the offline numbers, the live loop and
// the audit run the same per-sample code.
//
// Its rules, per sample and in this order:
// - Re-activation: the first sample, a plant sequence that went back by more than 100 (plant
//   restart), a model-time silence longer than 1.5 command deadlines, or reactivate() (a caller
//   whose record has a hole: a missing sample is not something the controller saw). The law
//   starts over from the input in force, as a bumpless activation does.
// - A duplicate, reordered or non-finite sample is skipped; the next one continues with dt over
//   both periods.
// - The yield peak (PeakGuard, with FeedObserver when a sample carries no C_Af): the law
//   regulates to the setpoint in force and its output is capped left of the peak, here, so that
//   the live controller and the re-execution clamp alike.
// - Faults: a law that throws (activate or update) or returns a non-finite output puts the
//   controller in ROLE_FAULT; it stops commanding until an epoch names a role again.
// - Ownership (OwnershipPolicy) decides the role from the supervisor's epochs and from who the
//   plant applies; the role does not change u, so the re-execution's role is informational.
// - Retune: the changed keys in the request's order, the gains (kp, ki, kd) last.
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cstr/controller.hpp"
#include "cstr/feed_observer.hpp"
#include "cstr/loop_enums.hpp"  // ControlRole
#include "cstr/peak_guard.hpp"

namespace cstr {

/// One plant measurement, as the session needs it (a DDS Measurement or a recorded row).
struct Sample {
  uint64_t seq = 0;
  double model_time = 0.0;  // [min]
  double setpoint = 0.0;    // C_B setpoint [mol/L]
  double c_b = 0.0;
  double c_a = 0.0;
  double u_applied = 0.0;                                  // the input the plant applied over the last period [1/min]
  uint64_t applied_command_seq = 0;                        // the sample the applied command answered
  std::string_view applied_controller;                     // who supplied u_applied ("" = nobody yet)
  bool plant_applies_commands = false;                     // the plant is in NORMAL mode (not starting, not fail-safe)
  double c_af = std::numeric_limits<double>::quiet_NaN();  // feed in force [mol/L]; NaN = not measured
};

/// The role was set (also to the same role: the caller publishes its status either way).
struct RoleChange {
  ControlRole before = ControlRole::Standby;
  ControlRole after = ControlRole::Standby;
  std::string why;
  // The last sample answered, and its u, when it was set: the event and the status published
  // with the change report these (a status's commands_sent counts commands up to last_seq).
  uint64_t last_seq = 0;
  double last_u = 0.0;
  [[nodiscard]] bool changed() const noexcept { return before != after; }
};

/// Who owns the loop as far as this controller knows, and the claim it makes on the plant's
/// exclusive-ownership reader. Roles come from the supervisor's epochs (onEpoch) and from what
/// the plant applies (onApplied): a standby that the plant applies, past the hand-over of its
/// own demotion and for long enough, has the loop by failover; an active controller not named by
/// the supervisor that sees another owner applied yields.
class OwnershipPolicy {
 public:
  OwnershipPolicy(std::string controller_id, double deadline_periods);

  /// The supervisor names `named` in charge at `epoch`. A stale epoch is ignored (nullopt).
  /// `last_seq` is the last sample answered (where a demotion starts its hand-over).
  std::optional<RoleChange> onEpoch(uint32_t epoch, std::string_view named, std::string_view reason, uint64_t last_seq);
  /// One sample the law answers (before its update): who the plant applied decides failover.
  std::optional<RoleChange> onApplied(const Sample& m, uint64_t last_seq);
  /// The law failed: FAULT, no more commands until an epoch names a role again.
  RoleChange fault(std::string why, uint64_t last_seq);

  /// Samples within which a new owner's first command reaches the plant after a change of owner:
  /// the command deadline (ceil) plus one.
  [[nodiscard]] uint64_t handOver() const noexcept { return hand_over_; }
  /// The ownership strength this loop claims (cstr/ownership_strength.hpp: 1000 + 2E named by
  /// epoch E; 1000 + 2E + 1 in charge by a failover the supervisor has not confirmed yet), or
  /// nullopt when not in charge. The plant allows no more (PlantArbiter::entitledStrength).
  [[nodiscard]] std::optional<int32_t> claim() const noexcept;

  [[nodiscard]] ControlRole role() const noexcept { return role_; }
  [[nodiscard]] uint32_t epoch() const noexcept { return epoch_; }
  [[nodiscard]] const std::string& named() const noexcept { return named_; }  // "" before any epoch
  [[nodiscard]] uint64_t appliedStreak() const noexcept { return applied_streak_; }

 private:
  RoleChange set(ControlRole role, std::string why, uint64_t last_seq);

  std::string id_;
  uint64_t hand_over_;
  ControlRole role_ = ControlRole::Standby;  // a (re)started controller never claims on its own
  uint32_t epoch_ = 0;
  std::string named_;  // who the supervisor put in charge
  // Our answers still applied after a demotion, until the new owner's first command arrives,
  // are the hand-over, not a failover back to us.
  bool demoted_ = false;
  uint64_t demoted_at_seq_ = 0;
  std::string last_other_owner_;  // the last other controller the plant applied (a failover's origin)
  bool took_over_ = false;        // active by ownership after another controller had the loop
  uint64_t applied_streak_ = 0;   // consecutive answered samples that applied our command
};

/// The ownership strength of one command writer serving several loops: the lowest claim when it
/// is in charge of every loop, else the standby priority. Each new epoch's controller is
/// then strictly stronger than the last (no tie: Fast DDS would break it by GUID), and one in
/// charge by an unconfirmed failover sits between the failed owner and the next epoch.
class WriterStrength {
 public:
  explicit WriterStrength(int32_t standby_priority) : priority_(standby_priority) {}
  void add(const OwnershipPolicy& loop) noexcept;
  [[nodiscard]] int32_t value() const noexcept;

 private:
  int32_t priority_;
  bool in_charge_everywhere_ = true;
  int32_t lowest_claim_ = INT32_MAX;
};

struct SessionConfig {
  std::string controller_id;      // compared with Sample::applied_controller
  double period = 0.01;           // nominal sample period [model min]: the first dt
  double deadline_periods = 3.0;  // command deadline [periods]: the hand-over and the silence limit
  void validate() const;          // throws ParameterError naming the field and its range
};

/// Why the law was (re-)activated on a sample.
enum class Activation {
  None,          // not activated on this sample
  First,         // the first sample the session answers
  PlantRestart,  // the plant's sequence went back by more than 100 samples
  Silence,       // no sample for longer than silenceLimit() of model time
  Requested,     // reactivate() was called (a caller that lost track of the stream)
};
std::string_view toString(Activation a) noexcept;

struct Answer {
  enum class Kind {
    Skipped,   // a duplicate, reordered or non-finite sample: nothing changed, nothing to send
    Answered,  // the law ran: u is its output
    Faulted,   // the law threw or returned a non-finite output: FAULT (the last role change)
  };
  Kind kind = Kind::Skipped;
  double u = 0.0;
  bool command = false;                        // send u: answered, and not in FAULT
  Activation activation = Activation::None;    // the law was (re-)activated on this sample, and why
  Activation reactivating = Activation::None;  // PlantRestart or Silence found on this sample (log it)
  double silence = 0.0;                        // [model min] since the last answered sample, when Silence
  uint64_t previous_seq = 0;                   // the last answered sample before a PlantRestart
  std::string fault;                           // what the law said, when Faulted
  std::optional<PeakAssessment> peak;          // the guard's view of this sample (with a guard)
  bool capped = false;                         // the guard cut the law's output to peak->u_cap
  std::vector<RoleChange> roles;               // in order; empty on most samples (no allocation then)
};

class ControlSession {
 public:
  /// `peak_guard`: the yield-peak guard (cstr/peak_guard.hpp), with the law's limits in place of
  /// the rules' own. Every session that drives this reactor has one (reactorGuard()); none only
  /// for tests of the lifecycle with laws that are not about this reactor.
  ControlSession(SessionConfig config, std::unique_ptr<Controller> controller,
                 std::optional<PeakGuardRules> peak_guard = std::nullopt);
  /// The same over a law the caller keeps, which must outlive the session (the studies read the
  /// law's state after the run).
  ControlSession(SessionConfig config, Controller& controller, std::optional<PeakGuardRules> peak_guard = std::nullopt);

  /// One sample: the only entry point of the control law's lifecycle.
  Answer onSample(const Sample& m);
  /// Activates the law on `m` without answering it: a loop whose state before its first sample
  /// is known (a study's steady state before the step at t = 0). The next sample is answered
  /// with dt from m.model_time. Answered (u = m.u_applied), or Faulted if the law cannot start.
  Answer activateOn(const Sample& m);
  /// The supervisor's ActiveController for this loop (nullopt: stale epoch, ignored).
  std::optional<RoleChange> onEpoch(uint32_t epoch, std::string_view named, std::string_view reason);
  /// Live parameter change: the non-gain keys in the given order, then kp, ki, kd (the output
  /// stays continuous: Controller::setParameter). Returns (key, why) for each key the law
  /// refused; the others are applied.
  std::vector<std::pair<std::string, std::string>> retune(const std::vector<std::pair<std::string, double>>& changes);
  /// The next sample activates the law afresh (Activation::Requested).
  void reactivate() noexcept;
  /// The law's answer to the last sample was in fact u (recorded): its state continues from u, as
  /// align() makes a standby continue from the input in force. For a re-execution that started
  /// warm, not knowing the state (an integral) the controller had built before the record.
  void continueFrom(double u);

  [[nodiscard]] bool activated() const noexcept { return activated_; }
  [[nodiscard]] uint64_t lastSeq() const noexcept { return last_seq_; }  // last sample the law answered
  [[nodiscard]] double lastU() const noexcept { return last_u_; }
  [[nodiscard]] double lastModelTime() const noexcept { return last_model_time_; }  // of lastSeq() [min]
  /// Model time without samples after which the law re-activates: 1.5 command deadlines.
  [[nodiscard]] double silenceLimit() const noexcept { return config_.deadline_periods * config_.period * 1.5; }
  [[nodiscard]] ControlRole role() const noexcept { return ownership_.role(); }
  [[nodiscard]] const OwnershipPolicy& ownership() const noexcept { return ownership_; }
  [[nodiscard]] const Controller& controller() const noexcept { return *controller_; }
  [[nodiscard]] const SessionConfig& config() const noexcept { return config_; }
  [[nodiscard]] const std::optional<PeakGuardRules>& peakGuardRules() const noexcept { return guard_rules_; }

 private:
  Answer faulted(Answer a, std::string why);
  /// The guard's view of `m`, and the setpoint the law regulates to.
  double setpointInForce(const Sample& m, double dt, Answer& a);
  /// Activates the law on `m` (regulating to r); false (and `a` Faulted) if it cannot start.
  bool activate(const Sample& m, double r, Answer& a);
  void makeGuard();

  ControlSession(SessionConfig config, std::unique_ptr<Controller> owned, Controller* controller,
                 std::optional<PeakGuardRules> peak_guard);

  SessionConfig config_;
  std::unique_ptr<Controller> owned_;  // null when the caller keeps the law
  Controller* controller_;             // never null
  OwnershipPolicy ownership_;
  std::optional<PeakGuardRules> guard_rules_;
  std::optional<PeakGuard> guard_;
  std::optional<FeedObserver> observer_;
  bool activated_ = false;
  Activation pending_ = Activation::First;  // why the next activation happens
  uint64_t last_seq_ = 0;
  double last_model_time_ = 0.0;
  double last_u_ = 0.0;
};

}  // namespace cstr
