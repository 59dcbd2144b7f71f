#include "cstr/loop_supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>

#include "cstr/number_text.hpp"
#include "cstr/validation.hpp"
#include "cstr/plant_sequence.hpp"

namespace cstr {

namespace {
long long millis(double s) { return static_cast<long long>(s * 1e3); }
/// A plant event reported once a second while its condition lasts (refused or clipped commands)
/// stands as an alarm until hold_s have passed without a new one.
bool heldWithin(int64_t last_event_ns, int64_t now_ns, double hold_s) {
  return last_event_ns > 0 && static_cast<double>(now_ns - last_event_ns) * 1e-9 < hold_s;
}
}  // namespace

void SupervisorRules::validate() const {
  if (name.empty()) throw ParameterError("name: must not be empty");
  requireInRange("recovery_window [s]", recovery_window_s, 0.0, 60.0);
  requireInRange("stale_status [s]", stale_status_s, 0.05, 60.0);
  requireInRange("silence_periods", silence_periods, 1.0, 1e4);
  requireInRange("refusal_hold [s]", refusal_hold_s, 0.1, 3600.0);
  requireInRange("startup_settle [s]", startup_settle_s, 0.0, 60.0);
  requireInRange("failover_grace [s]", failover_grace_s, 0.0, 60.0);
  requireInRange("follow_plant [s]", follow_plant_s, 0.1, 60.0);
  requireInRange("recovery_wait [s]", recovery_wait_s, 0.0, 600.0);
  peak_guard.validate();
  performance.validate();
}

LoopSupervisor::LoopSupervisor(std::string loop_id, SupervisorRules rules)
    : id_(std::move(loop_id)),
      rules_(std::move(rules)),
      guard_((rules_.validate(), rules_.peak_guard)),
      monitor_(rules_.performance) {}

// ---------------------------------------------------------------------------------------------
// Inputs

std::optional<SupervisorEvent> LoopSupervisor::onStatus(const ControllerReport& r, bool fresh, bool writer_alive,
                                                        double now_s) {
  auto [it, discovered] = controllers_.try_emplace(r.id);
  auto& c = it->second;
  c.writer_alive = writer_alive;
  if (!fresh) return std::nullopt;
  c.report = r;
  c.last_seen_s = now_s;
  epoch_seen_ = std::max(epoch_seen_, r.epoch);
  if (!discovered) return std::nullopt;
  if (next_order_ == 0) first_controller_s_ = now_s;
  c.order = next_order_++;
  c.alive = c.writer_alive;
  return SupervisorEvent{EventSeverity::Info, "controller.discovered",
                         "controller '" + r.id + "' (" + r.algorithm + ", " + std::string(toString(r.role)) +
                             ", epoch " + std::to_string(r.epoch) + ", strength " + std::to_string(r.strength) + ")",
                         static_cast<double>(r.strength), 0};
}

SampleKind LoopSupervisor::onSample(const PlantSample& m, double now_s, SupervisorActions& out) {
  SampleKind kind = SampleKind::First;
  if (sample_) {
    const auto& prev = *sample_;
    const bool plant_restarted = plantRestarted(prev.seq, m.seq);
    if (m.seq <= prev.seq && !plant_restarted) return SampleKind::Duplicate;  // or reordered
    if (plant_restarted) {
      out.emplace_back(SupervisorEvent{
          EventSeverity::Warning, "plant.restarted",
          "plant sequence went back from " + std::to_string(prev.seq) + " to " + std::to_string(m.seq), 0.0, m.seq});
      applied_since_ = m.seq;
      kind = SampleKind::PlantRestarted;
    } else {
      const double dt =
          static_cast<double>(m.wall_time_ns - prev.wall_time_ns) * 1e-9 / static_cast<double>(m.seq - prev.seq);
      if (dt > 1e-5 && dt < 60.0) {
        // The first interval sets the estimate; later ones only nudge it (jitter is not a new period).
        wall_period_s_ = period_samples_ == 0 ? dt : 0.95 * wall_period_s_ + 0.05 * dt;
        ++period_samples_;
      }
      if (m.applied_controller != prev.applied_controller) applied_since_ = m.seq;
      kind = SampleKind::Next;
    }
  } else {
    applied_since_ = m.seq;
  }
  sample_ = m;
  last_sample_s_ = now_s;
  ++samples_received_;
  peak_ = guard_.assess(m.c_af, m.setpoint, m.u_applied, 0.0);
  updatePerformance(m, now_s, out);
  if (m.mode != PlantMode::FailSafe) failsafe_since_.reset();
  else if (!failsafe_since_) failsafe_since_ = m.seq;
  // Per sample, not per loop pass: a fail-safe episode shorter than one pass is still an alarm.
  if (decided_)
    setAlarm(out, "plant.failsafe", m.mode == PlantMode::FailSafe,
             "the plant is in fail-safe (no valid command within its deadline) since sample " +
                 std::to_string(failsafe_since_.value_or(m.seq)),
             now_s);
  return kind;
}

std::optional<SupervisorEvent> LoopSupervisor::onAnnouncement(const EpochDecision& a) {
  epoch_seen_ = std::max(epoch_seen_, a.epoch);
  // A higher epoch than ours comes from another supervisor: follow it, as the controllers do.
  if (a.epoch <= epoch_) return std::nullopt;
  std::optional<SupervisorEvent> e;
  if (decided_)
    e = SupervisorEvent{EventSeverity::Warning, "active.adopted",
                        "epoch " + std::to_string(a.epoch) + " from '" + a.by + "' names '" + a.controller + "' (" +
                            a.reason + "); another supervisor is deciding for this loop",
                        static_cast<double>(a.epoch), 0};
  epoch_ = a.epoch;
  active_ = a.controller;
  return e;
}

// ---------------------------------------------------------------------------------------------
// Decisions

SupervisorActions LoopSupervisor::updateLiveness(double now_s) {
  SupervisorActions out;
  for (auto& [id, c] : controllers_) {
    const bool was = c.alive;
    const double silent = now_s - c.last_seen_s;
    c.alive = c.writer_alive && silent <= rules_.stale_status_s;
    if (was && !c.alive)
      out.emplace_back(SupervisorEvent{EventSeverity::Warning, "controller.lost",
                                       "controller '" + id + "' lost: " +
                                           (c.writer_alive ? "no status for " + std::to_string(millis(silent)) + " ms"
                                                           : std::string("its status writer lost liveliness")) +
                                           (id == active_ ? " (it is the active controller)" : ""),
                                       silent, 0});
    else if (!was && c.alive)
      out.emplace_back(SupervisorEvent{
          EventSeverity::Info, "controller.alive",
          "controller '" + id + "' is alive again (" + std::string(toString(c.report.role)) + ")", 0.0, 0});
  }
  return out;
}

bool LoopSupervisor::readyToDecide(double now_s, const PassFacts& f) const {
  const double listened = now_s - started_s_;
  // After a supervisor restart (a controller or a peer holds an epoch: epoch_seen covers every
  // status and announcement), the controller the plant applies is the ground truth: decide
  // nothing before a measurement has shown it, or a slow start (seen under ASan) names a
  // controller from statuses alone and the loop changes hands.
  if (epoch_seen_ > 0 && !sample_ && listened < rules_.recovery_wait_s) return false;
  // Likewise while the plant applies a controller whose status has not arrived yet.
  if (sample_ && !sample_->applied_controller.empty() && controller(sample_->applied_controller) == nullptr &&
      listened < rules_.recovery_wait_s)
    return false;
  if (listened >= rules_.recovery_window_s) return true;
  // Early when everything others hold has visibly arrived: the plant's measurement, a status from
  // every matched status writer, and an active controller that the plant is applying.
  if (!sample_) return false;
  if (f.status_writers_matched == 0 || static_cast<int>(f.status_writers_seen) < f.status_writers_matched) return false;
  const auto* applied = controller(sample_->applied_controller);
  return applied != nullptr && applied->alive && applied->report.role == ControlRole::Active;
}

bool LoopSupervisor::plantApplies(const std::string& controller_id, double now_s) const {
  return sample_ && !controller_id.empty() && sample_->mode == PlantMode::Normal &&
         sample_->applied_controller == controller_id &&
         now_s - last_sample_s_ <= std::max(rules_.stale_status_s, 3.0 * wall_period_s_);
}

SupervisorActions LoopSupervisor::decideAtStart(double now_s, const PassFacts& f) {
  SupervisorActions out;
  // Epochs only grow: start from the highest anyone still holds (epoch_seen folds in every
  // status and every peer supervisor's announcement as they arrive).
  const uint32_t epoch = std::max(epoch_, epoch_seen_);
  const std::string applied = sample_ ? sample_->applied_controller : "";

  std::string active;
  std::string how;
  if (epoch == 0) {
    // No supervisor ever decided for this loop: a controller reporting "active" at epoch 0 is
    // only the strongest standby the plant applies by ownership. Leave it to the start-up choice.
  } else if (!active_.empty() && alive(active_)) {
    active = active_;
    how = "from another supervisor's announcement";
  } else {
    const SupervisedController* best = nullptr;
    for (const auto& [id, c] : controllers_) {
      if (!c.alive || c.report.role != ControlRole::Active) continue;
      // The plant's choice is the ground truth: while it applies someone we have not heard yet,
      // wait for that one (resumeAfterRestart) rather than name another.
      if (!applied.empty() && id != applied) continue;
      // Prefer the one the plant applies, then the newest epoch, then the first seen.
      auto rank = [&](const SupervisedController& v) {
        return std::make_tuple(v.report.id == applied, v.report.epoch, -static_cast<int64_t>(v.order));
      };
      if (best == nullptr || rank(c) > rank(*best)) best = &c;
    }
    if (best != nullptr) {
      active = best->report.id;
      how = "from its status (role active" + std::string(active == applied ? ", applied by the plant)" : ")");
    }
  }
  epoch_ = epoch;
  epoch_seen_ = epoch;
  std::string found;
  if (!active.empty()) {
    out.emplace_back(name(active, epoch, rules_.name, "recovered"));
    found = "active '" + active + "' epoch " + std::to_string(epoch) + " " + how;
  } else {
    active_.clear();
    found = epoch > 0 ? "no live active controller (highest epoch seen " + std::to_string(epoch) + ")"
                      : "no active controller";
  }
  if (sample_) {
    const auto& m = *sample_;
    out.emplace_back(SetpointTaken{m.setpoint});
    found += "; setpoint " + significant(m.setpoint) + " mol/L and C_Af " + significant(m.c_af) +
             " mol/L from the plant at sample " + std::to_string(m.seq) + " (" + std::string(toString(m.mode)) +
             ", applying '" + m.applied_controller + "')";
  } else {
    found += "; no measurement yet";
  }
  found +=
      "; controllers: " + knownControllers() + "; " + std::to_string(f.events_received) + " event(s) received so far";
  decided_ = true;
  decided_s_ = now_s;
  out.emplace_back(
      SupervisorEvent{EventSeverity::Info, "supervisor.recovered", found, static_cast<double>(epoch), sampleSeq()});
  return out;
}

SupervisorActions LoopSupervisor::supervise(double now_s) {
  SupervisorActions out;
  // Only a supervisor creates epochs, so a controller in charge under a newer epoch than ours
  // carries a decision we missed (a status that arrived after the recovery window): follow it,
  // and republish it so that our own older announcement is not what late joiners get.
  const SupervisedController* newer = nullptr;
  for (const auto& [id, c] : controllers_)
    if (c.alive && c.report.role == ControlRole::Active && c.report.epoch > epoch_ &&
        (newer == nullptr || c.report.epoch > newer->report.epoch))
      newer = &c;
  if (newer != nullptr) {
    const std::string id = newer->report.id;
    const uint32_t epoch = newer->report.epoch;
    out.emplace_back(SupervisorEvent{EventSeverity::Warning, "active.adopted",
                                     "'" + id + "' is in charge under epoch " + std::to_string(epoch) +
                                         ", newer than ours (" + std::to_string(epoch_) + " naming '" + active_ +
                                         "'); following it",
                                     static_cast<double>(epoch), 0});
    out.emplace_back(name(id, epoch, rules_.name, "recovered"));
  }
  if (active_.empty() && std::max(epoch_, epoch_seen_) > 0) {
    resumeAfterRestart(now_s, out);
    return out;
  }
  if (active_.empty()) {
    // Nobody was ever put in charge of this loop: the named initial controller, or the strongest.
    const SupervisedController* pick = nullptr;
    if (!rules_.initial_controller.empty()) {
      if (alive(rules_.initial_controller)) pick = controller(rules_.initial_controller);
    } else if (now_s - first_controller_s_ >= rules_.startup_settle_s) {
      // Controllers start in any order: give the others a moment so priorities can be compared.
      pick = strongestAlive();
    }
    if (pick == nullptr) return out;
    const uint32_t epoch = std::max(epoch_, epoch_seen_) + 1;
    const std::string id = pick->report.id;
    out.emplace_back(name(id, epoch, rules_.name, "startup"));
    out.emplace_back(
        SupervisorEvent{EventSeverity::Info, "controller.selected",
                        "'" + id + "' put in charge at start-up (epoch " + std::to_string(epoch) + ", " +
                            (rules_.initial_controller.empty() ? "strongest alive" : "--initial-controller") + ")",
                        static_cast<double>(epoch), 0});
    return out;
  }
  // Two in charge: the named controller is alive, but the plant applies another live one. That
  // one took over while the named one was dead and kept its failover strength, above the named
  // one's (ownership_strength.hpp), and the named one came back before we confirmed the failover.
  // Neither steps down by itself. The data path is the ground truth: confirm the applied one
  // under a new epoch, as after any failover (bumpless: it keeps the loop); a swap puts it back.
  if (alive(active_) && mismatch_since_s_ && now_s - *mismatch_since_s_ > rules_.follow_plant_s && sample_ &&
      alive(sample_->applied_controller) && plantApplies(sample_->applied_controller, now_s)) {
    const std::string from = active_, to = sample_->applied_controller;
    const uint32_t epoch = std::max(epoch_, epoch_seen_) + 1;
    const auto held_ms = millis(now_s - *mismatch_since_s_);
    auto decision = name(to, epoch, rules_.name, "followed");
    decision.lost = from;
    out.emplace_back(std::move(decision));
    out.emplace_back(SupervisorEvent{EventSeverity::Alarm, "active.followed",
                                     "the plant applied '" + to + "', not the named '" + from + "', for " +
                                         std::to_string(held_ms) + " ms; '" + to +
                                         "' confirmed in charge as the plant applies it (epoch " +
                                         std::to_string(epoch) + "); cstrctl swap " + from + " puts it back",
                                     static_cast<double>(epoch), sampleSeq()});
    mismatch_since_s_.reset();
    return out;
  }
  // Status late on a starved host (seen under ASan), but the plant still applies the active one:
  // the data path is the ground truth, and a failover now would take the loop from a working owner.
  if (alive(active_) || plantApplies(active_, now_s)) {
    active_dead_since_s_.reset();
    return out;
  }
  if (!active_dead_since_s_) active_dead_since_s_ = now_s;
  // The plant's exclusive-ownership reader has already moved to the strongest live standby; the
  // supervisor only confirms that with a new epoch, so strengths follow the plant's choice.
  const std::string from = active_;
  std::string to;
  uint64_t sample = 0;
  std::string why;
  if (sample_) {
    const auto& m = *sample_;
    if (!m.applied_controller.empty() && m.applied_controller != from && alive(m.applied_controller)) {
      to = m.applied_controller;
      sample = applied_since_;
      why = "took over at sample " + std::to_string(sample);
    }
  }
  if (to.empty() && now_s - *active_dead_since_s_ > rules_.failover_grace_s) {
    if (const auto* pick = strongestAlive(from)) {
      to = pick->report.id;
      sample = sampleSeq();
      why = "chosen as the strongest alive standby (the plant had not moved to it)";
    }
  }
  if (to.empty()) return out;  // no-controller alarm is raised by updateAlarms; the plant is in fail-safe
  const uint32_t epoch = std::max(epoch_, epoch_seen_) + 1;
  auto decision = name(to, epoch, rules_.name, "failover");
  decision.lost = from;
  out.emplace_back(std::move(decision));
  out.emplace_back(
      SupervisorEvent{EventSeverity::Alarm, "failover",
                      "active controller '" + from + "' lost; '" + to + "' " + why + "; epoch " + std::to_string(epoch),
                      static_cast<double>(epoch), sample});
  // The loop is in charge again, but one controller is gone: active.dead stands while it stays
  // dead (updateAlarms), and until acknowledged after it is back.
  lost_ = from;
  lost_text_ =
      "active controller '" + from + "' was lost; '" + to + "' " + why + " (epoch " + std::to_string(epoch) + ")";
  return out;
}

void LoopSupervisor::resumeAfterRestart(double now_s, SupervisorActions& out) {
  // A decision exists (epoch > 0) but its controller was not heard within the recovery window
  // (slow discovery on a loaded host). Never start over with --initial-controller here: that would
  // swap away from a controller in charge. Adopt the one the plant applies once its status says it
  // is active; only if none turns up, choose the strongest alive one under a new epoch.
  const uint32_t epoch = std::max(epoch_, epoch_seen_);
  const std::string applied = sample_ ? sample_->applied_controller : "";
  const SupervisedController* c = controller(applied);
  if (c != nullptr && c->alive && c->report.role == ControlRole::Active) {
    out.emplace_back(name(applied, std::max(epoch, c->report.epoch), rules_.name, "recovered"));
    out.emplace_back(SupervisorEvent{EventSeverity::Info, "active.adopted",
                                     "'" + applied + "' is in charge (the plant applies it, its status says active); " +
                                         "epoch " + std::to_string(epoch_) + " kept",
                                     static_cast<double>(epoch_), 0});
    return;
  }
  const double waited = now_s - decided_s_;
  // A measurement applying nobody: the plant holds its fail-safe input, so pick one after the
  // grace period. No measurement yet: whom the plant applies is unknown, so wait for it (up to
  // recovery_wait_s) instead of naming the strongest, which would take the loop from its owner.
  const bool plant_holds = sample_ && applied.empty();
  if (!(plant_holds && waited > rules_.failover_grace_s) && waited <= rules_.recovery_wait_s) return;
  std::string id;
  std::string why;
  if (plantApplies(applied, now_s)) {
    // Its status never came (a starved host), but the plant applies it: confirm the owner
    // rather than move the loop.
    id = applied;
    why = "confirmed, as the plant applies it";
  } else if (const SupervisedController* pick = strongestAlive()) {
    id = pick->report.id;
    why = "chosen as the strongest alive";
  } else {
    return;  // no-controller alarm; the plant holds its fail-safe input
  }
  out.emplace_back(name(id, epoch + 1, rules_.name, "failover"));
  out.emplace_back(SupervisorEvent{EventSeverity::Alarm, "failover",
                                   "no live active controller found after the supervisor started (plant applies '" +
                                       applied + "'); '" + id + "' " + why + "; epoch " + std::to_string(epoch + 1),
                                   static_cast<double>(epoch + 1), sampleSeq()});
}

SupervisorActions LoopSupervisor::updateAlarms(double now_s, const PassFacts& f) {
  SupervisorActions out;
  const PlantSample* m = sample_ ? &*sample_ : nullptr;
  // Silence as we lived it: a long gap since our last pass is our own stall, credited at most
  // kSilenceCredit, so that a host that descheduled us does not make the plant look silent.
  constexpr double kSilenceCredit = 0.05;
  const double pass = last_pass_s_ ? now_s - *last_pass_s_ : 0.0;
  last_pass_s_ = now_s;
  if (samples_received_ != samples_at_last_pass_) silence_s_ = 0.0;
  else silence_s_ += std::min(pass, kSilenceCredit);
  samples_at_last_pass_ = samples_received_;
  const double silence_limit = rules_.silence_periods * wall_period_s_;
  if (m != nullptr)
    setAlarm(out, "measurement.silent", silence_s_ > silence_limit,
             "no measurement for " + std::to_string(millis(now_s - last_sample_s_)) + " ms (period " +
                 significant(wall_period_s_ * 1e3, 3) + " ms); last sample " + std::to_string(m->seq),
             now_s);
  else  // never heard: discovery on a loaded host takes seconds, so allow recovery_wait_s first
    setAlarm(out, "measurement.silent", silence_s_ > std::max(silence_limit, rules_.recovery_wait_s),
             "no measurement from the plant since the supervisor started", now_s);
  for (auto& c : alarms_.flush(now_s)) out.emplace_back(std::move(c));
  const auto* active = controller(active_);
  const bool active_dead = !active_.empty() && (active == nullptr || !active->alive);
  if (!lost_.empty() && (alive(lost_) || lost_ == active_)) lost_.clear();  // restarted, or named again
  setAlarm(out, "active.dead", active_dead || !lost_.empty(),
           active_dead ? "active controller '" + active_ + "' is dead" : lost_text_ + "; it is still dead", now_s);
  updatePeakAlarms(out, now_s, f);
  setAlarm(out, "active.fault", active != nullptr && active->alive && active->report.role == ControlRole::Fault,
           "active controller '" + active_ + "' reports a fault", now_s);
  // A swap that timed out, or commands of the active one being refused, leave the plant under
  // another controller than the one in charge: say so once it lasts longer than a swap takes.
  const bool mismatch = m != nullptr && active != nullptr && active->alive && !m->applied_controller.empty() &&
                        m->applied_controller != active_;
  if (!mismatch) mismatch_since_s_.reset();
  else if (!mismatch_since_s_) mismatch_since_s_ = now_s;
  setAlarm(out, "active.not-applied", mismatch && now_s - *mismatch_since_s_ > rules_.failover_grace_s,
           "the plant applies '" + (m ? m->applied_controller : std::string()) + "', not the active controller '" +
               active_ + "' (epoch " + std::to_string(epoch_) + ")",
           now_s);
  const bool any_alive =
      std::any_of(controllers_.begin(), controllers_.end(), [](const auto& kv) { return kv.second.alive; });
  setAlarm(out, "no-controller", !any_alive, "no controller alive for loop " + id_, now_s, EventSeverity::Critical);
  // Redundancy lost: the active one works, but nobody could take over if it failed.
  const bool standby_left = std::any_of(controllers_.begin(), controllers_.end(), [&](const auto& kv) {
    return kv.first != active_ && kv.second.alive && kv.second.report.role != ControlRole::Fault;
  });
  setAlarm(out, "redundancy.lost", active != nullptr && active->alive && !standby_left,
           "no standby left for loop " + id_ + ": if '" + active_ + "' fails, the plant holds fail-safe", now_s,
           EventSeverity::Warning, AlarmRules{rules_.redundancy_delay_s});
  const bool refusing = heldWithin(f.last_refusal_wall_ns, f.wall_now_ns, rules_.refusal_hold_s);
  setAlarm(out, "command.refused", refusing, "the plant refuses commands: " + f.last_refusal_text, now_s);
  // The historian repeats its disk-refusal event while it lasts: the record of this loop is at risk.
  const bool unrecorded = heldWithin(f.last_storage_fault_wall_ns, f.wall_now_ns, rules_.refusal_hold_s);
  setAlarm(out, "historian.disk_full", unrecorded,
           "the historian cannot write the record: " + f.last_storage_fault_text, now_s);
  // The historian hears no measurement while this supervisor does: the record has a hole. (With
  // the plant itself silent, measurement.silent is the alarm, and the historian's silence its echo.)
  const bool unheard = heldWithin(f.last_record_silence_wall_ns, f.wall_now_ns, rules_.refusal_hold_s) &&
                       sample_.has_value() && !alarms_.active("measurement.silent");
  setAlarm(out, "historian.silent", unheard, "the record misses measurements: " + f.last_record_silence_text, now_s);
  return out;
}

void LoopSupervisor::updatePerformance(const PlantSample& m, double now_s, SupervisorActions& out) {
  if (!std::isfinite(m.c_b)) return;
  // Against the setpoint in force: an unreachable one is setpoint.unreachable, not a deviation;
  // or against the economic target the law in charge aims at instead (mpc's max_yield = 1).
  const PerformanceState p =
      monitor_.update({m.model_time, reference(), m.c_b, m.u_applied, rules_.peak_guard.limits.u_min,
                       rules_.peak_guard.limits.u_max, m.mode == PlantMode::Normal});
  if (!decided_) return;
  setAlarm(out, "loop.saturated", p.saturated, p.saturated_text, now_s);
  setAlarm(out, "loop.deviation", p.deviating, p.deviation_text, now_s, EventSeverity::Warning);
  setAlarm(out, "loop.oscillating", p.oscillating, p.oscillation_text, now_s, EventSeverity::Warning);
}

double LoopSupervisor::reference() const {
  const auto it = controllers_.find(active_);
  const bool economic = it != controllers_.end() && it->second.alive && std::isfinite(it->second.report.target_c_b);
  return economic ? it->second.report.target_c_b : peak_->setpoint;
}

void LoopSupervisor::updatePeakAlarms(SupervisorActions& out, double now_s, const PassFacts& f) {
  const PlantSample* m = sample_ ? &*sample_ : nullptr;
  const bool have = m != nullptr && peak_.has_value();
  const PeakAssessment a = have ? *peak_ : PeakAssessment{};
  // The loop holds what it can (the controllers clamp to it): say so for as long as it lasts. The
  // texts are made only while a condition holds (a cleared alarm keeps its last text).
  const bool clamped = have && a.clamped();
  setAlarm(out, "setpoint.unreachable", clamped,
           clamped
               ? "setpoint C_B = " + significant(a.requested, 5) + " mol/L is unreachable at C_Af = " +
                     significant(a.caf, 5) + " mol/L; the loop holds " + significant(a.setpoint, 5) +
                     " mol/L, the most it can hold left of the yield peak (D* = " + significant(a.d_peak, 4) + " 1/min)"
               : std::string(),
           now_s, EventSeverity::Warning);
  const bool past = have && m->mode == PlantMode::Normal && a.branch == Branch::High;
  setAlarm(out, "loop.past_peak", past,
           past ? "D = " + significant(m->u_applied, 4) + " 1/min is past the yield peak D* = " +
                      significant(a.d_peak, 4) + " 1/min at C_Af = " + significant(a.caf, 4) +
                      " mol/L, where more D gives less C_B; the controller steers back to the low branch"
                : std::string(),
           now_s);
  // The plant's slew-limit events: one alarm that clears once the commands have stayed inside the
  // limit for refusal_hold_s.
  const bool slewing = heldWithin(f.last_slew_wall_ns, f.wall_now_ns, rules_.refusal_hold_s);
  setAlarm(out, "command.slew_limited", slewing, "the plant clips commands at its slew limit: " + f.last_slew_text,
           now_s);
}

EpochDecision LoopSupervisor::swapTo(const std::string& controller, const std::string& by) {
  return name(controller, std::max(epoch_, epoch_seen_) + 1, by, "swap");
}

std::optional<AlarmChange> LoopSupervisor::forgedRequest(const std::string& text, double now_s) {
  return alarms_.latch("request.forged", static_cast<int>(EventSeverity::Alarm), text, now_s, sampleSeq());
}

EpochDecision LoopSupervisor::name(const std::string& controller, uint32_t epoch, const std::string& by,
                                   const std::string& reason) {
  active_ = controller;
  epoch_ = epoch;
  epoch_seen_ = std::max(epoch_seen_, epoch);
  active_dead_since_s_.reset();
  return EpochDecision{controller, epoch, by, reason, {}};
}

void LoopSupervisor::setAlarm(SupervisorActions& out, const std::string& code, bool on, const std::string& text,
                              double now_s, EventSeverity severity, const AlarmRules& rules) {
  if (auto c = alarms_.update(code, on, static_cast<int>(severity), text, now_s, sampleSeq(), rules))
    out.emplace_back(std::move(*c));
}

// ---------------------------------------------------------------------------------------------
// State

const SupervisedController* LoopSupervisor::controller(const std::string& controller_id) const {
  auto it = controllers_.find(controller_id);
  return it == controllers_.end() ? nullptr : &it->second;
}

bool LoopSupervisor::alive(const std::string& controller_id) const {
  const auto* c = controller(controller_id);
  return c != nullptr && c->alive;
}

const SupervisedController* LoopSupervisor::strongestAlive(const std::string& except) const {
  const SupervisedController* best = nullptr;
  for (const auto& [cid, c] : controllers_) {
    if (!c.alive || cid == except || c.report.role == ControlRole::Fault) continue;
    if (best == nullptr || c.report.strength > best->report.strength ||
        (c.report.strength == best->report.strength && c.order < best->order))
      best = &c;
  }
  return best;
}

std::string LoopSupervisor::knownControllers() const {
  if (controllers_.empty()) return "none";
  std::string s;
  for (const auto& [cid, c] : controllers_) {
    if (!s.empty()) s += ", ";
    s += cid + " (" + (c.alive ? std::string(toString(c.report.role)) : std::string("lost")) + ")";
  }
  return s;
}

}  // namespace cstr
