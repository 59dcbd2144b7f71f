#pragma once
// LoopSupervisor: the supervisor's decisions for one loop, made once and without DDS. Who is
// put in charge at start-up (--initial-controller, else the strongest alive after a settle
// time), how a restarted supervisor resumes the controller the plant applies, when a lost
// active controller's successor is confirmed with a new epoch (failover), that epochs never go
// below the highest one seen, which controllers are alive, and which alarms stand.
//
// cstr-supervisor translates DDS samples into the plain inputs below, calls it, and carries out
// what it returns: epochs to publish, events to record, alarm changes to announce. Times are
// seconds on one monotonic clock (the service passes the steady clock), so a unit test advances
// them by hand.
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "cstr/alarm_book.hpp"
#include "cstr/control_performance.hpp"
#include "cstr/control_session.hpp"
#include "cstr/loop_enums.hpp"  // PlantMode, ControlRole, EventSeverity
#include "cstr/peak_guard.hpp"

namespace cstr {

/// What the decisions read of one plant measurement.
struct PlantSample {
  uint64_t seq = 0;
  int64_t wall_time_ns = 0;  // the plant's stamp: the sample period is estimated from these
  PlantMode mode = PlantMode::Starting;
  std::string applied_controller;  // "" = nobody
  double u_applied = 0.0;
  double setpoint = 0.0;                                  // C_B [mol/L]
  double c_af = 0.0;                                      // [mol/L]
  double model_time = 0.0;                                // [min]: the performance monitor's clock
  double c_b = std::numeric_limits<double>::quiet_NaN();  // [mol/L]; NaN: not monitored
};

/// What the decisions read of one controller status.
struct ControllerReport {
  std::string id;
  std::string algorithm;
  ControlRole role = ControlRole::Standby;
  int32_t strength = 0;  // a standby's strength is its priority
  uint32_t epoch = 0;    // the newest epoch the controller heard
  // What the law aims at in place of the setpoint (Controller::economicTarget) [mol/L]; NaN:
  // the setpoint in force.
  double target_c_b = std::numeric_limits<double>::quiet_NaN();
};

/// One controller as the supervisor knows it.
struct SupervisedController {
  ControllerReport report;  // the newest one received
  double last_seen_s = 0.0;
  uint64_t order = 0;         // discovery order: "the first alive one" on a tie
  bool writer_alive = false;  // DDS liveliness of its status writer
  bool alive = false;         // writer_alive and a status within stale_status_s
};

struct SupervisorRules {
  std::string name = "supervisor";  // the `by` of its epochs and the source of its events
  std::string initial_controller;   // "" = the first alive controller with the highest priority
  double recovery_window_s = 1.0;   // listen before deciding anything after start
  double stale_status_s = 0.5;      // a controller silent this long is dead
  // Measurement silence alarm, in sample periods: 0.5 s at 10 ms. The plant's fail-safe reacts in
  // 3 periods on its own; this alarm is for an operator, and must not fire on a scheduling hiccup.
  double silence_periods = 50.0;
  double redundancy_delay_s = 1.0;  // no standby for this long: redundancy.lost
  double refusal_hold_s = 5.0;      // the refused-commands alarm clears this long after the last one
  double startup_settle_s = 0.5;    // after the first controller appears, compare priorities
  double failover_grace_s = 1.0;    // active dead, no standby applied: pick one ourselves
  double recovery_wait_s = 5.0;     // after a restart, wait this long for the status of the one applied
  // The live active controller not applied this long while the plant applies another live one
  // (300 periods at 10 ms; a swap takes 50 ms): the supervisor follows the plant.
  double follow_plant_s = 3.0;
  // The yield peak and the setpoint in force, assessed from each measurement by the rule the
  // controllers apply (cstr/peak_guard.hpp): setpoint.unreachable and loop.past_peak.
  PeakGuardRules peak_guard;
  // Saturation, deviation and oscillation on the plant's model time (cstr/control_performance.hpp).
  PerformanceRules performance;
  void validate() const;  // throws ParameterError naming the field and its range
};

/// "Publish epoch E naming controller X": the ActiveController sample to write.
struct EpochDecision {
  std::string controller;
  uint32_t epoch = 0;
  std::string by;
  std::string reason;  // "startup", "recovered", "failover", "followed" (the plant's choice), "swap"
  std::string lost;    // failover, followed: the controller named before (its pending swaps are void)
};

/// An event to record (code, text, value and sample as on the wire).
struct SupervisorEvent {
  EventSeverity severity = EventSeverity::Info;
  std::string code;
  std::string text;
  double value = 0.0;
  uint64_t sample = 0;
};

/// The start-up decision took the setpoint from the plant: stand for it.
struct SetpointTaken {
  double value = 0.0;
};

/// Carried out in order.
using SupervisorAction = std::variant<EpochDecision, SupervisorEvent, AlarmChange, SetpointTaken>;
using SupervisorActions = std::vector<SupervisorAction>;

/// What the service knows beyond one loop's samples, read by the decisions of one pass.
struct PassFacts {
  int status_writers_matched = 0;       // matched ControllerStatus writers (all loops)
  std::size_t status_writers_seen = 0;  // of which a status arrived
  std::size_t events_received = 0;      // events of this loop received so far (for the recovery text)
  int64_t wall_now_ns = 0;
  int64_t last_refusal_wall_ns = 0;         // newest command.refused.* event from the plant (0: none)
  std::string last_refusal_text;            // "source: text", already made printable
  int64_t last_slew_wall_ns = 0;            // newest command.slew_limited event from the plant (0: none)
  std::string last_slew_text;               // its text, already made printable
  int64_t last_storage_fault_wall_ns = 0;   // newest historian.disk_full event (any loop; 0: none)
  std::string last_storage_fault_text;      // its text, already made printable
  int64_t last_record_silence_wall_ns = 0;  // newest historian.silent event (any loop; 0: none)
  std::string last_record_silence_text;     // its text, already made printable
};

/// How a measurement relates to the one before.
enum class SampleKind { First, Next, Duplicate, PlantRestarted };

class LoopSupervisor {
 public:
  LoopSupervisor(std::string loop_id, SupervisorRules rules);

  /// The supervisor starts listening: the recovery window runs from here.
  void start(double now_s) noexcept { started_s_ = now_s; }

  // Inputs -----------------------------------------------------------------------------------

  /// A status sample. `fresh`: not seen before (a re-read sample only refreshes the writer's
  /// liveliness). Returns controller.discovered for a new controller.
  std::optional<SupervisorEvent> onStatus(const ControllerReport& r, bool fresh, bool writer_alive, double now_s);
  /// A measurement. Duplicates and reordered samples change nothing.
  SampleKind onSample(const PlantSample& m, double now_s, SupervisorActions& out);
  /// Another supervisor's (or our own, echoed) ActiveController: epoch_seen, and a higher epoch
  /// than ours is followed. Returns active.adopted once the start-up decision is made.
  std::optional<SupervisorEvent> onAnnouncement(const EpochDecision& a);

  // Decisions of one pass, in this order (requests deferred until the start-up decision run
  // between decideAtStart and supervise) --------------------------------------------------------

  SupervisorActions updateLiveness(double now_s);
  [[nodiscard]] bool readyToDecide(double now_s, const PassFacts& f) const;
  SupervisorActions decideAtStart(double now_s, const PassFacts& f);
  SupervisorActions supervise(double now_s);
  SupervisorActions updateAlarms(double now_s, const PassFacts& f);

  /// An operator's swap: the next epoch names `controller` (the caller checked it may).
  EpochDecision swapTo(const std::string& controller, const std::string& by);
  std::optional<AlarmChange> acknowledge(const std::string& id_or_code, const std::string& by, double now_s) {
    return alarms_.acknowledge(id_or_code, by, now_s);
  }
  /// A request whose identity is forged (cstr/request_identity.hpp): `request.forged`, an alarm
  /// that stands until an operator acknowledges it (someone holds a certificate and lies with it).
  std::optional<AlarmChange> forgedRequest(const std::string& text, double now_s);

  // State ------------------------------------------------------------------------------------

  [[nodiscard]] const std::string& id() const noexcept { return id_; }
  [[nodiscard]] const std::string& active() const noexcept { return active_; }
  [[nodiscard]] uint32_t epoch() const noexcept { return epoch_; }
  [[nodiscard]] uint32_t epochSeen() const noexcept { return epoch_seen_; }
  [[nodiscard]] bool decided() const noexcept { return decided_; }
  [[nodiscard]] uint64_t appliedSince() const noexcept { return applied_since_; }
  [[nodiscard]] double wallPeriod() const noexcept { return wall_period_s_; }
  [[nodiscard]] const AlarmBook& alarms() const noexcept { return alarms_; }
  /// The guard's view of the newest measurement: the setpoint in force, the peak, the branch.
  [[nodiscard]] const std::optional<PeakAssessment>& peak() const noexcept { return peak_; }
  /// The setpoints the guarded loop can hold at this C_Af: what a setpoint request may ask.
  [[nodiscard]] ReachableSet reachable(double caf) const { return guard_.reachable(caf); }
  [[nodiscard]] const std::map<std::string, SupervisedController>& controllers() const noexcept { return controllers_; }
  [[nodiscard]] const SupervisedController* controller(const std::string& id) const;
  [[nodiscard]] bool alive(const std::string& id) const;
  /// The alive, non-fault controller with the highest strength (= priority); the earliest seen on a tie.
  [[nodiscard]] const SupervisedController* strongestAlive(const std::string& except = {}) const;
  /// "pid (active), hybrid (lost)" for messages: a dead controller's role is "lost", as in status.
  [[nodiscard]] std::string knownControllers() const;
  /// The newest measurement is fresh (within stale_status_s, or 3 sample periods if longer) and
  /// shows the plant in normal mode applying this controller.
  [[nodiscard]] bool plantApplies(const std::string& controller_id, double now_s) const;

 private:
  EpochDecision name(const std::string& controller, uint32_t epoch, const std::string& by, const std::string& reason);
  void resumeAfterRestart(double now_s, SupervisorActions& out);
  void updatePeakAlarms(SupervisorActions& out, double now_s, const PassFacts& f);
  void updatePerformance(const PlantSample& m, double now_s, SupervisorActions& out);
  /// The C_B the loop is judged against: the active law's economic target, else the setpoint in
  /// force within the peak's reach (needs peak_).
  [[nodiscard]] double reference() const;
  void setAlarm(SupervisorActions& out, const std::string& code, bool on, const std::string& text, double now_s,
                EventSeverity severity = EventSeverity::Alarm, const AlarmRules& rules = {});
  [[nodiscard]] uint64_t sampleSeq() const noexcept { return sample_ ? sample_->seq : 0; }

  std::string id_;
  SupervisorRules rules_;
  double started_s_ = 0.0;
  // Plant.
  std::optional<PlantSample> sample_;  // the newest
  PeakGuard guard_;
  std::optional<PeakAssessment> peak_;  // of the newest sample
  ControlPerformanceMonitor monitor_;
  std::optional<uint64_t> failsafe_since_;  // the first sample of the fail-safe episode in progress
  double last_sample_s_ = 0.0;
  double wall_period_s_ = 0.01;  // estimated from the plant's stamps; the silence alarm scales with it
  uint64_t period_samples_ = 0;  // measurements that went into wall_period_s_
  uint64_t applied_since_ = 0;   // first seq at which the current applied_controller appeared
  // Decisions.
  std::string active_;
  uint32_t epoch_ = 0;
  uint32_t epoch_seen_ = 0;  // the highest epoch anyone announced (never go below it)
  bool decided_ = false;     // the start-up / recovery decision is made
  double decided_s_ = 0.0;
  std::optional<double> active_dead_since_s_;
  std::optional<double> mismatch_since_s_;  // the plant applies someone other than the live active one
  // The last active controller lost to a failover, and its successor: active.dead stands while it
  // stays dead (an operator restarts it), not only the instant before the failover.
  std::string lost_;
  std::string lost_text_;
  // Controllers, keyed by id.
  std::map<std::string, SupervisedController> controllers_;
  uint64_t next_order_ = 0;
  double first_controller_s_ = 0.0;
  AlarmBook alarms_;
  // Measurement silence as this supervisor lived it: a pass after a stall of our own (the host
  // descheduled us) adds at most kSilenceCredit, so our lateness is not the plant's silence.
  double silence_s_ = 0.0;
  uint64_t samples_received_ = 0;
  uint64_t samples_at_last_pass_ = 0;
  std::optional<double> last_pass_s_;
};

}  // namespace cstr
