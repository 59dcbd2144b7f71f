#include "supervisor_service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fastdds/dds/core/LoanableSequence.hpp>

#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"

namespace cstr::supervisor {

using cstr::msg::Severity;
namespace fdds = eprosima::fastdds::dds;

namespace {
double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
long long millis(Clock::duration d) { return std::chrono::duration_cast<std::chrono::milliseconds>(d).count(); }
}  // namespace

void SupervisorConfig::validate() const {
  if (loops.empty()) throw ParameterError("loop: at least one loop id is needed");
  for (const auto& l : loops) tooling::validateLoopId(l);
  if (name.empty()) throw ParameterError("name: must not be empty");
  if (!initial_controller.empty()) tooling::validateIdentifier("initial-controller", initial_controller);
  requireInRange("u_max [1/min]", u_max, 1e-6, 1e3);
  requireInRange("recovery_window [s]", recovery_window_s, 0.0, 60.0);
  requireInRange("stale_status [s]", stale_status_s, 0.05, 60.0);
  requireInRange("silence_periods", silence_periods, 1.0, 1e4);
  requireInRange("refusal_hold [s]", refusal_hold_s, 0.1, 3600.0);
  requireInRange("startup_settle [s]", startup_settle_s, 0.0, 60.0);
  requireInRange("failover_grace [s]", failover_grace_s, 0.0, 60.0);
  requireInRange("recovery_wait [s]", recovery_wait_s, 0.0, 600.0);
  model.validate();
}

SupervisorService::SupervisorService(const dds::ParticipantOptions& o, SupervisorConfig config)
    : config_(std::move(config)) {
  config_.validate();
  participant_ = std::make_unique<dds::Participant>(o);
  auto& p = *participant_;
  // Readers first: our own events and decisions come back through them like everyone else's.
  measurements_ = std::make_unique<decltype(measurements_)::element_type>(p, dds::topic::kMeasurement,
                                                                          "measurement_reader", &wakeup_);
  statuses_ =
      std::make_unique<decltype(statuses_)::element_type>(p, dds::topic::kControllerStatus, "status_reader", &wakeup_);
  event_reader_ =
      std::make_unique<decltype(event_reader_)::element_type>(p, dds::topic::kEvent, "event_reader", &wakeup_);
  active_in_ =
      std::make_unique<decltype(active_in_)::element_type>(p, dds::topic::kActiveController, "state_reader", &wakeup_);
  requests_ = std::make_unique<decltype(requests_)::element_type>(p, dds::topic::kRequest, "request_reader", &wakeup_);
  setpoint_in_ =
      std::make_unique<decltype(setpoint_in_)::element_type>(p, dds::topic::kSetpoint, "state_reader", &wakeup_);
  events_ = std::make_unique<dds::EventLog>(p, config_.name);
  active_out_ = std::make_unique<decltype(active_out_)::element_type>(p, dds::topic::kActiveController, "state_writer");
  setpoint_out_ = std::make_unique<decltype(setpoint_out_)::element_type>(p, dds::topic::kSetpoint, "state_writer");
  disturbance_out_ =
      std::make_unique<decltype(disturbance_out_)::element_type>(p, dds::topic::kDisturbance, "state_writer");
  tuning_out_ = std::make_unique<decltype(tuning_out_)::element_type>(p, dds::topic::kTuning, "request_writer");
  reply_out_ = std::make_unique<decltype(reply_out_)::element_type>(p, dds::topic::kReply, "request_writer");
  auto& t = tooling::telemetry();
  for (const auto& id : config_.loops) {
    LoopState& l = loops_[id];
    l.id = id;
    l.swaps_total = &t.counter("cstr_supervisor_swaps_total", "Swaps requested by an operator and published",
                               {{"loop", id}});
    l.failovers_total = &t.counter("cstr_supervisor_failovers_total",
                                   "Failovers the supervisor decided (active controller lost)", {{"loop", id}});
    l.standing_alarms = &t.gauge("cstr_supervisor_standing_alarms",
                                 "Alarms standing (active, or cleared and not yet acknowledged)", {{"loop", id}});
  }
  t.watchEndpoints(participant_->endpointTotals());
}

SupervisorService::~SupervisorService() = default;

LoopState* SupervisorService::loop(const std::string& id) {
  auto it = loops_.find(id);
  return it == loops_.end() ? nullptr : &it->second;
}

// ---------------------------------------------------------------------------------------------
// Inputs

void SupervisorService::readStatuses(Clock::time_point now) {
  // read, not take: with KEEP_LAST(1) per instance the reader's cache holds each controller's
  // newest status, and its instance state tells whether the status writer is still alive.
  fdds::LoanableSequence<cstr::msg::ControllerStatus> data;
  fdds::SampleInfoSeq infos;
  if (statuses_->raw()->read(data, infos) != ReturnCode_t::RETCODE_OK) return;
  for (fdds::LoanableCollection::size_type i = 0; i < infos.length(); ++i) {
    const auto& info = infos[i];
    if (!info.valid_data) continue;
    const auto& s = data[i];
    LoopState* l = loop(s.loop_id());
    if (l == nullptr) continue;
    auto [it, discovered] = l->controllers.try_emplace(s.controller_id());
    auto& c = it->second;
    c.writer_alive = info.instance_state == fdds::ALIVE_INSTANCE_STATE;
    if (info.sample_state != fdds::NOT_READ_SAMPLE_STATE) continue;
    c.status = s;
    c.last_seen = now;
    status_writers_seen_.insert(info.publication_handle);
    l->epoch_seen = std::max(l->epoch_seen, s.epoch());
    if (discovered) {
      if (l->next_order == 0) l->first_controller_at = now;
      c.order = l->next_order++;
      c.alive = c.writer_alive;
      events_->raise(l->id, Severity::SEVERITY_INFO, "controller.discovered",
                     "controller '" + s.controller_id() + "' (" + s.algorithm() + ", " + roleName(s.role()) +
                         ", epoch " + std::to_string(s.epoch()) + ", strength " + std::to_string(s.strength()) + ")",
                     s.strength());
    }
  }
  statuses_->raw()->return_loan(data, infos);
}

void SupervisorService::onMeasurement(const cstr::msg::Measurement& m, Clock::time_point now) {
  LoopState* l = loop(m.loop_id());
  if (l == nullptr) return;
  if (l->measurement) {
    const auto& prev = *l->measurement;
    const bool plant_restarted = m.seq() + 100 < prev.seq();
    if (m.seq() <= prev.seq() && !plant_restarted) return;  // duplicate or reordered
    if (plant_restarted) {
      events_->raise(l->id, Severity::SEVERITY_WARNING, "plant.restarted",
                     "plant sequence went back from " + std::to_string(prev.seq()) + " to " + std::to_string(m.seq()),
                     0.0, m.seq());
      l->has_prev = false;
      l->applied_since = m.seq();
    } else {
      const double dt = static_cast<double>(m.wall_time_ns() - prev.wall_time_ns()) * 1e-9 /
                        static_cast<double>(m.seq() - prev.seq());
      if (dt > 1e-5 && dt < 60.0) {
        // The first interval sets the estimate; later ones only nudge it (jitter is not a new period).
        l->wall_period_s = l->period_samples == 0 ? dt : 0.95 * l->wall_period_s + 0.05 * dt;
        ++l->period_samples;
      }
      l->prev_u_applied = prev.u_applied();
      l->has_prev = true;
      if (m.applied_controller() != prev.applied_controller()) l->applied_since = m.seq();
    }
  } else {
    l->applied_since = m.seq();
  }
  l->measurement = m;
  l->last_measurement_at = now;
  ++l->measurements_received;
  // Per sample, not per loop pass: a fail-safe episode shorter than one pass is still an alarm.
  if (l->decided)
    setAlarm(
        *l, "plant.failsafe", m.mode() == cstr::msg::PLANT_FAILSAFE,
        "the plant is in fail-safe (no valid command within its deadline) since sample " + std::to_string(m.seq()));
  if (l->decided && !l->setpoint) {
    // The plant was not heard within the recovery window: its setpoint is the one to stand for.
    publishSetpoint(*l, m.setpoint(), config_.name + " (recovered)", 0);
    events_->raise(l->id, Severity::SEVERITY_INFO, "setpoint.recovered",
                   "setpoint " + fmt(m.setpoint()) + " mol/L taken from the plant at sample " + std::to_string(m.seq()),
                   m.setpoint(), m.seq());
  }
  completeOnMeasurement(*l, now);
}

void SupervisorService::onEvent(const cstr::msg::Event& e) {
  LoopState* l = loop(e.loop_id());
  if (l == nullptr) return;
  l->events.push_back(e);
  while (l->events.size() > kMaxEvents) l->events.pop_front();
  if (e.code().rfind("command.refused", 0) == 0 && e.wall_time_ns() > l->last_refusal_wall_ns) {
    l->last_refusal_wall_ns = e.wall_time_ns();
    l->last_refusal_text = e.source() + ": " + e.text();
  }
}

void SupervisorService::drainInputs(Clock::time_point now) {
  readStatuses(now);
  cstr::msg::Measurement m;
  while (measurements_->take(m)) onMeasurement(m, now);
  cstr::msg::Event e;
  while (event_reader_->take(e)) onEvent(e);
  cstr::msg::ActiveController a;
  while (active_in_->take(a)) {
    LoopState* l = loop(a.loop_id());
    if (l == nullptr) continue;
    l->epoch_seen = std::max(l->epoch_seen, a.epoch());
    // A higher epoch than ours comes from another supervisor: follow it, as the controllers do.
    if (a.epoch() > l->epoch) {
      if (l->decided)
        events_->raise(l->id, Severity::SEVERITY_WARNING, "active.adopted",
                       "epoch " + std::to_string(a.epoch()) + " from '" + a.requested_by() + "' names '" +
                           a.controller_id() + "' (" + a.reason() + "); another supervisor is deciding for this loop",
                       a.epoch());
      l->epoch = a.epoch();
      l->active_id = a.controller_id();
    }
  }
  cstr::msg::Setpoint sp;
  fdds::SampleInfo info;
  while (setpoint_in_->take(sp, &info)) {
    LoopState* l = loop(sp.loop_id());
    // Our own writes come back here too; they are in l->setpoint already.
    if (l == nullptr || info.sample_identity.writer_guid() == setpoint_out_->raw()->guid()) continue;
    // Only what the plant would apply (it checks the same, and alarms on the rest).
    const double caf = l->measurement ? l->measurement->c_af() : config_.model.caf_s;
    if (!std::isfinite(sp.value()) || !reachableSet(config_.model, caf, 0.0, config_.u_max).contains(sp.value()))
      continue;
    if (l->setpoint && *l->setpoint == sp.value()) continue;
    events_->raise(l->id, Severity::SEVERITY_INFO, "setpoint.adopted",
                   "setpoint C_B = " + fmt(sp.value()) + " mol/L written by '" + sp.requested_by() + "' (was " +
                       (l->setpoint ? fmt(*l->setpoint) : std::string("unknown")) +
                       "): another writer (a peer supervisor, a replay) set it, and the plant applies it",
                   sp.value(), l->measurement ? l->measurement->seq() : 0);
    l->setpoint = sp.value();
  }
  completeOnStatus(now);
  cstr::msg::Request r;
  while (requests_->take(r)) onRequest(r, now);
}

// ---------------------------------------------------------------------------------------------
// Supervision

void SupervisorService::updateLiveness(LoopState& l, Clock::time_point now) {
  const auto stale = std::chrono::duration<double>(config_.stale_status_s);
  for (auto& [id, c] : l.controllers) {
    const bool was = c.alive;
    const auto silent = now - c.last_seen;
    c.alive = c.writer_alive && silent <= stale;
    if (was && !c.alive)
      events_->raise(l.id, Severity::SEVERITY_WARNING, "controller.lost",
                     "controller '" + id + "' lost: " +
                         (c.writer_alive ? "no status for " + std::to_string(millis(silent)) + " ms"
                                         : std::string("its status writer lost liveliness")) +
                         (id == l.active_id ? " (it is the active controller)" : ""),
                     seconds(silent));
    else if (!was && c.alive)
      events_->raise(l.id, Severity::SEVERITY_INFO, "controller.alive",
                     "controller '" + id + "' is alive again (" + roleName(c.status.role()) + ")");
  }
}

bool SupervisorService::readyToDecide(const LoopState& l, Clock::time_point now) const {
  const double listened = seconds(now - started_);
  // After a supervisor restart (a controller or a peer holds an epoch: epoch_seen covers every
  // status and announcement), the controller the plant applies is the ground truth: decide
  // nothing before a measurement has shown it, or a slow start (seen under ASan) names a
  // controller from statuses alone and the loop changes hands.
  if (l.epoch_seen > 0 && !l.measurement && listened < config_.recovery_wait_s) return false;
  // Likewise while the plant applies a controller whose status has not arrived yet.
  if (l.measurement && !l.measurement->applied_controller().empty() &&
      l.controller(l.measurement->applied_controller()) == nullptr && listened < config_.recovery_wait_s)
    return false;
  if (listened >= config_.recovery_window_s) return true;
  // Early when everything others hold has visibly arrived: the plant's measurement, a status from
  // every matched status writer, and an active controller that the plant is applying.
  if (!l.measurement) return false;
  const int matched = statuses_->status().matched.load();
  if (matched == 0 || static_cast<int>(status_writers_seen_.size()) < matched) return false;
  const auto* applied = l.controller(l.measurement->applied_controller());
  return applied != nullptr && applied->alive && applied->status.role() == cstr::msg::ROLE_ACTIVE;
}

bool SupervisorService::plantApplies(const LoopState& l, const std::string& controller_id, Clock::time_point now) const {
  return l.measurement && !controller_id.empty() && l.measurement->mode() == cstr::msg::PLANT_NORMAL &&
         l.measurement->applied_controller() == controller_id &&
         seconds(now - l.last_measurement_at) <= std::max(config_.stale_status_s, 3.0 * l.wall_period_s);
}

void SupervisorService::decideAtStart(LoopState& l) {
  // Epochs only grow: start from the highest anyone still holds (epoch_seen folds in every
  // status and every peer supervisor's announcement as they arrive).
  const uint32_t epoch = std::max(l.epoch, l.epoch_seen);
  const std::string applied = l.measurement ? l.measurement->applied_controller() : "";

  std::string active;
  std::string how;
  if (epoch == 0) {
    // No supervisor ever decided for this loop: a controller reporting "active" at epoch 0 is
    // only the strongest standby the plant applies by ownership. Leave it to the start-up choice.
  } else if (!l.active_id.empty() && l.alive(l.active_id)) {
    active = l.active_id;
    how = "from another supervisor's announcement";
  } else {
    const ControllerView* best = nullptr;
    for (const auto& [id, c] : l.controllers) {
      if (!c.alive || c.status.role() != cstr::msg::ROLE_ACTIVE) continue;
      // The plant's choice is the ground truth: while it applies someone we have not heard yet,
      // wait for that one (resumeAfterRestart) rather than name another.
      if (!applied.empty() && id != applied) continue;
      // Prefer the one the plant applies, then the newest epoch, then the first seen.
      auto rank = [&](const ControllerView& v) {
        return std::make_tuple(v.status.controller_id() == applied, v.status.epoch(), -static_cast<int64_t>(v.order));
      };
      if (best == nullptr || rank(c) > rank(*best)) best = &c;
    }
    if (best != nullptr) {
      active = best->status.controller_id();
      how = "from its status (role active" + std::string(active == applied ? ", applied by the plant)" : ")");
    }
  }
  l.epoch = epoch;
  l.epoch_seen = epoch;
  std::string found;
  if (!active.empty()) {
    publishActive(l, active, epoch, config_.name, "recovered");
    found = "active '" + active + "' epoch " + std::to_string(epoch) + " " + how;
  } else {
    l.active_id.clear();
    found = epoch > 0 ? "no live active controller (highest epoch seen " + std::to_string(epoch) + ")"
                      : "no active controller";
  }
  if (l.measurement) {
    const auto& m = *l.measurement;
    publishSetpoint(l, m.setpoint(), config_.name + " (recovered)", 0);
    found += "; setpoint " + fmt(m.setpoint()) + " mol/L and C_Af " + fmt(m.c_af()) +
             " mol/L from the plant at sample " + std::to_string(m.seq()) + " (" + modeName(m.mode()) + ", applying '" +
             m.applied_controller() + "')";
  } else {
    found += "; no measurement yet";
  }
  found +=
      "; controllers: " + l.knownControllers() + "; " + std::to_string(l.events.size()) + " event(s) received so far";
  l.decided = true;
  l.decided_at = Clock::now();
  events_->raise(l.id, Severity::SEVERITY_INFO, "supervisor.recovered", found, epoch,
                 l.measurement ? l.measurement->seq() : 0);
}

void SupervisorService::supervise(LoopState& l, Clock::time_point now) {
  // Only a supervisor creates epochs, so a controller in charge under a newer epoch than ours
  // carries a decision we missed (a status that arrived after the recovery window): follow it,
  // and republish it so that our own older announcement is not what late joiners get.
  const ControllerView* newer = nullptr;
  for (const auto& [id, c] : l.controllers)
    if (c.alive && c.status.role() == cstr::msg::ROLE_ACTIVE && c.status.epoch() > l.epoch &&
        (newer == nullptr || c.status.epoch() > newer->status.epoch()))
      newer = &c;
  if (newer != nullptr) {
    const std::string id = newer->status.controller_id();
    const uint32_t epoch = newer->status.epoch();
    events_->raise(l.id, Severity::SEVERITY_WARNING, "active.adopted",
                   "'" + id + "' is in charge under epoch " + std::to_string(epoch) + ", newer than ours (" +
                       std::to_string(l.epoch) + " naming '" + l.active_id + "'); following it",
                   epoch);
    publishActive(l, id, epoch, config_.name, "recovered");
  }
  if (l.active_id.empty() && std::max(l.epoch, l.epoch_seen) > 0) {
    resumeAfterRestart(l, now);
    return;
  }
  if (l.active_id.empty()) {
    // Nobody was ever put in charge of this loop: the named initial controller, or the strongest.
    const ControllerView* pick = nullptr;
    if (!config_.initial_controller.empty()) {
      if (l.alive(config_.initial_controller)) pick = l.controller(config_.initial_controller);
    } else if (seconds(now - l.first_controller_at) >= config_.startup_settle_s) {
      // Controllers start in any order: give the others a moment so priorities can be compared.
      pick = l.strongestAlive();
    }
    if (pick == nullptr) return;
    const uint32_t epoch = std::max(l.epoch, l.epoch_seen) + 1;
    const std::string id = pick->status.controller_id();
    publishActive(l, id, epoch, config_.name, "startup");
    events_->raise(l.id, Severity::SEVERITY_INFO, "controller.selected",
                   "'" + id + "' put in charge at start-up (epoch " + std::to_string(epoch) + ", " +
                       (config_.initial_controller.empty() ? "strongest alive" : "--initial-controller") + ")",
                   epoch);
    return;
  }
  // Status late on a starved host (seen under ASan), but the plant still applies the active one:
  // the data path is the ground truth, and a failover now would take the loop from a working owner.
  if (l.alive(l.active_id) || plantApplies(l, l.active_id, now)) {
    l.active_dead_since = {};
    return;
  }
  if (l.active_dead_since == Clock::time_point{}) l.active_dead_since = now;
  // The plant's exclusive-ownership reader has already moved to the strongest live standby; the
  // supervisor only confirms that with a new epoch, so strengths follow the plant's choice.
  const std::string from = l.active_id;
  std::string to;
  uint64_t sample = 0;
  std::string why;
  if (l.measurement) {
    const auto& m = *l.measurement;
    if (!m.applied_controller().empty() && m.applied_controller() != from && l.alive(m.applied_controller())) {
      to = m.applied_controller();
      sample = l.applied_since;
      why = "took over at sample " + std::to_string(sample);
    }
  }
  if (to.empty() && seconds(now - l.active_dead_since) > config_.failover_grace_s) {
    if (const auto* pick = l.strongestAlive(from)) {
      to = pick->status.controller_id();
      sample = l.measurement ? l.measurement->seq() : 0;
      why = "chosen as the strongest alive standby (the plant had not moved to it)";
    }
  }
  if (to.empty()) return;  // no-controller alarm is raised by updateAlarms; the plant is in fail-safe
  const uint32_t epoch = std::max(l.epoch, l.epoch_seen) + 1;
  publishActive(l, to, epoch, config_.name, "failover");
  events_->raise(l.id, Severity::SEVERITY_ALARM, "failover",
                 "active controller '" + from + "' lost; '" + to + "' " + why + "; epoch " + std::to_string(epoch),
                 epoch, sample);
  // Over as soon as it is seen (the standby is in charge), but an operator must know: it stands
  // until acknowledged.
  latchAlarm(l, "active.dead",
             "active controller '" + from + "' was lost; '" + to + "' " + why + " (epoch " + std::to_string(epoch) + ")");
  // A swap to the controller that just died can no longer complete.
  for (auto it = pending_.begin(); it != pending_.end();) {
    if (it->loop == l.id && it->kind == Pending::Kind::Swap && it->controller == from) {
      reply(it->loop, it->client, it->request_id, msg::REPLY_REFUSED,
            "swap to '" + from + "' abandoned: it was lost before the plant applied it; failover to '" + to + "'");
      it = pending_.erase(it);
    } else {
      ++it;
    }
  }
}

void SupervisorService::resumeAfterRestart(LoopState& l, Clock::time_point now) {
  // A decision exists (epoch > 0) but its controller was not heard within the recovery window
  // (slow discovery on a loaded host). Never start over with --initial-controller here: that would
  // swap away from a controller in charge. Adopt the one the plant applies once its status says it
  // is active; only if none turns up, choose the strongest alive one under a new epoch.
  const uint32_t epoch = std::max(l.epoch, l.epoch_seen);
  const std::string applied = l.measurement ? l.measurement->applied_controller() : "";
  const ControllerView* c = l.controller(applied);
  if (c != nullptr && c->alive && c->status.role() == cstr::msg::ROLE_ACTIVE) {
    publishActive(l, applied, std::max(epoch, c->status.epoch()), config_.name, "recovered");
    events_->raise(l.id, Severity::SEVERITY_INFO, "active.adopted",
                   "'" + applied + "' is in charge (the plant applies it, its status says active); epoch " +
                       std::to_string(l.epoch) + " kept",
                   l.epoch);
    return;
  }
  const double waited = seconds(now - l.decided_at);
  // A measurement applying nobody: the plant holds its fail-safe input, so pick one after the
  // grace period. No measurement yet: whom the plant applies is unknown, so wait for it (up to
  // recovery_wait_s) instead of naming the strongest, which would take the loop from its owner.
  const bool plant_holds = l.measurement && applied.empty();
  if (!(plant_holds && waited > config_.failover_grace_s) && waited <= config_.recovery_wait_s) return;
  std::string id;
  std::string why;
  if (plantApplies(l, applied, now)) {
    // Its status never came (a starved host), but the plant applies it: confirm the owner
    // rather than move the loop.
    id = applied;
    why = "confirmed, as the plant applies it";
  } else if (const ControllerView* pick = l.strongestAlive()) {
    id = pick->status.controller_id();
    why = "chosen as the strongest alive";
  } else {
    return;  // no-controller alarm; the plant holds its fail-safe input
  }
  publishActive(l, id, epoch + 1, config_.name, "failover");
  events_->raise(l.id, Severity::SEVERITY_ALARM, "failover",
                 "no live active controller found after the supervisor started (plant applies '" + applied + "'); '" +
                     id + "' " + why + "; epoch " + std::to_string(epoch + 1),
                 epoch + 1, l.measurement ? l.measurement->seq() : 0);
}

void SupervisorService::announce(LoopState& l, const AlarmChange& c, const std::string& by) {
  const auto& a = c.alarm;
  const auto severity = static_cast<Severity>(a.severity);
  const std::string count = a.count > 1 ? " (" + std::to_string(a.count) + " times since it was raised)" : "";
  switch (c.kind) {
    case AlarmChange::Kind::Raised:
      events_->raise(l.id, severity, "alarm.raised", a.code + ": " + a.text, static_cast<double>(a.id), a.sample);
      break;
    case AlarmChange::Kind::Repeated:
      events_->raise(l.id, severity, "alarm.repeated", a.code + ": " + a.text + count, static_cast<double>(a.id), a.sample);
      break;
    case AlarmChange::Kind::Cleared:
      events_->raise(l.id, Severity::SEVERITY_INFO, "alarm.cleared", a.code + count + "; awaits acknowledgement",
                     static_cast<double>(a.id), a.sample);
      break;
    case AlarmChange::Kind::Acknowledged:
    case AlarmChange::Kind::Removed:
      if (!by.empty())
        events_->raise(l.id, Severity::SEVERITY_INFO, "alarm.acknowledged",
                       a.code + " (alarm " + std::to_string(a.id) + ") acknowledged by " + by +
                           (a.active ? "; the condition still holds" : "; cleared"),
                       static_cast<double>(a.id), a.sample);
      else
        events_->raise(l.id, Severity::SEVERITY_INFO, "alarm.cleared", a.code + count, static_cast<double>(a.id), a.sample);
      break;
  }
}

void SupervisorService::setAlarm(LoopState& l, const std::string& code, bool on, const std::string& text,
                                 Severity severity, const AlarmRules& rules) {
  const uint64_t sample = l.measurement ? l.measurement->seq() : 0;
  if (auto c = l.alarms.update(code, on, static_cast<int>(severity), text, steadySeconds(Clock::now()), sample, rules))
    announce(l, *c);
}

void SupervisorService::latchAlarm(LoopState& l, const std::string& code, const std::string& text, Severity severity) {
  const uint64_t sample = l.measurement ? l.measurement->seq() : 0;
  if (auto c = l.alarms.latch(code, static_cast<int>(severity), text, steadySeconds(Clock::now()), sample))
    announce(l, *c);
}

void SupervisorService::updateAlarms(LoopState& l, Clock::time_point now) {
  const auto* m = l.measurement ? &*l.measurement : nullptr;
  // Silence as we lived it: a long gap since our last pass is our own stall, credited at most
  // kSilenceCredit, so that a host that descheduled us does not make the plant look silent.
  constexpr double kSilenceCredit = 0.05;
  const double pass = l.last_pass == Clock::time_point{} ? 0.0 : seconds(now - l.last_pass);
  l.last_pass = now;
  if (l.measurements_received != l.measurements_at_last_pass)
    l.silence_s = 0.0;
  else
    l.silence_s += std::min(pass, kSilenceCredit);
  l.measurements_at_last_pass = l.measurements_received;
  const double silence_limit = config_.silence_periods * l.wall_period_s;
  if (m != nullptr)
    setAlarm(l, "measurement.silent", l.silence_s > silence_limit,
             "no measurement for " + std::to_string(millis(now - l.last_measurement_at)) + " ms (period " +
                 fmt(l.wall_period_s * 1e3, 3) + " ms); last sample " + std::to_string(m->seq()));
  else  // never heard: discovery on a loaded host takes seconds, so allow recovery_wait_s first
    setAlarm(l, "measurement.silent", l.silence_s > std::max(silence_limit, config_.recovery_wait_s),
             "no measurement from the plant since the supervisor started");
  for (const auto& c : l.alarms.flush(steadySeconds(now))) announce(l, c);
  const auto* active = l.controller(l.active_id);
  setAlarm(l, "active.dead", !l.active_id.empty() && (active == nullptr || !active->alive),
           "active controller '" + l.active_id + "' is dead");
  setAlarm(l, "active.fault", active != nullptr && active->alive && active->status.role() == cstr::msg::ROLE_FAULT,
           "active controller '" + l.active_id + "' reports a fault");
  // A swap that timed out, or commands of the active one being refused, leave the plant under
  // another controller than the one in charge: say so once it lasts longer than a swap takes.
  const bool mismatch = m != nullptr && active != nullptr && active->alive && !m->applied_controller().empty() &&
                        m->applied_controller() != l.active_id;
  if (!mismatch)
    l.mismatch_since = {};
  else if (l.mismatch_since == Clock::time_point{})
    l.mismatch_since = now;
  setAlarm(l, "active.not-applied", mismatch && seconds(now - l.mismatch_since) > config_.failover_grace_s,
           "the plant applies '" + (m ? m->applied_controller() : std::string()) + "', not the active controller '" +
               l.active_id + "' (epoch " + std::to_string(l.epoch) + ")");
  const bool any_alive =
      std::any_of(l.controllers.begin(), l.controllers.end(), [](const auto& kv) { return kv.second.alive; });
  setAlarm(l, "no-controller", !any_alive, "no controller alive for loop " + l.id, Severity::SEVERITY_CRITICAL);
  // Redundancy lost: the active one works, but nobody could take over if it failed.
  const bool standby_left = std::any_of(l.controllers.begin(), l.controllers.end(), [&](const auto& kv) {
    return kv.first != l.active_id && kv.second.alive && kv.second.status.role() != cstr::msg::ROLE_FAULT;
  });
  setAlarm(l, "redundancy.lost", active != nullptr && active->alive && !standby_left,
           "no standby left for loop " + l.id + ": if '" + l.active_id + "' fails, the plant holds fail-safe",
           Severity::SEVERITY_WARNING, AlarmRules{config_.redundancy_delay_s});
  const bool refusing = l.last_refusal_wall_ns > 0 &&
                        static_cast<double>(dds::wallNowNs() - l.last_refusal_wall_ns) * 1e-9 < config_.refusal_hold_s;
  setAlarm(l, "command.refused", refusing, "the plant refuses commands: " + printable(l.last_refusal_text, 160));
}

void SupervisorService::publishActive(LoopState& l, const std::string& id, uint32_t epoch, const std::string& by,
                                      const std::string& reason) {
  cstr::msg::ActiveController a;
  a.loop_id(l.id);
  a.controller_id(id);
  a.epoch(epoch);
  a.requested_by(by);
  a.reason(reason);
  a.wall_time_ns(dds::wallNowNs());
  if (reason == "swap") l.swaps_total->Increment();
  if (reason == "failover") l.failovers_total->Increment();
  if (!active_out_->write(a))
    events_->raise(l.id, Severity::SEVERITY_ALARM, "active.write_failed",
                   "could not publish active controller '" + id + "' epoch " + std::to_string(epoch), epoch);
  l.active_id = id;
  l.epoch = epoch;
  l.epoch_seen = std::max(l.epoch_seen, epoch);
  l.active_dead_since = {};
}

void SupervisorService::publishSetpoint(LoopState& l, double value, const std::string& by, uint64_t request_id) {
  cstr::msg::Setpoint s;
  s.loop_id(l.id);
  s.value(value);
  s.requested_by(by);
  s.request_id(request_id);
  if (!setpoint_out_->write(s))
    events_->raise(l.id, Severity::SEVERITY_ALARM, "setpoint.write_failed", "could not publish setpoint " + fmt(value),
                   value);
  l.setpoint = value;
}

void SupervisorService::run() {
  started_ = Clock::now();
  for (const auto& [id, l] : loops_)
    events_->raise(id, Severity::SEVERITY_INFO, "supervisor.started",
                   config_.name + " supervising loop " + id + "; learning the state others hold for up to " +
                       fmt(config_.recovery_window_s) + " s before deciding");
  spdlog::info("supervisor: {} loop(s), u_max {} 1/min, initial controller '{}'", loops_.size(), config_.u_max,
               config_.initial_controller);
  while (!tooling::stopRequested()) {
    tooling::telemetry().alive();  // READY=1, watchdog, health file: a stuck loop stops them
    // Measurements wake us every sample; the bound keeps silence and staleness checks running
    // when nothing arrives at all.
    wakeup_.waitFor(std::chrono::milliseconds(10));
    const auto now = Clock::now();
    drainInputs(now);
    for (auto& [id, l] : loops_) {
      updateLiveness(l, now);
      if (!l.decided) {
        if (!readyToDecide(l, now)) continue;
        decideAtStart(l);
        std::vector<cstr::msg::Request> waiting;
        for (auto it = deferred_.begin(); it != deferred_.end();) {
          if (it->loop_id() == id) {
            waiting.push_back(std::move(*it));
            it = deferred_.erase(it);
          } else {
            ++it;
          }
        }
        for (const auto& r : waiting) onRequest(r, now);
      }
      supervise(l, now);
      updateAlarms(l, now);
      l.standing_alarms->Set(static_cast<double>(l.alarms.standing().size()));
    }
    expirePending(now);
  }
  for (const auto& p : pending_)
    reply(p.loop, p.client, p.request_id, msg::REPLY_TIMEOUT, "the supervisor is shutting down; outcome unknown");
  pending_.clear();
  for (const auto& [id, l] : loops_)
    events_->raise(id, Severity::SEVERITY_INFO, "supervisor.stopped",
                   config_.name + " stopped; active '" + l.active_id + "' epoch " + std::to_string(l.epoch));
  reply_out_->flush(dds::kShutdownFlush);  // the shutdown replies above
  events_->flush(dds::kShutdownFlush);
}

}  // namespace cstr::supervisor
