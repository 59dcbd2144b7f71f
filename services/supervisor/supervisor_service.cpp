#include "supervisor_service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"

namespace cstr::supervisor {

using cstr::msg::Severity;

void SupervisorConfig::validate() const {
  if (loops.empty()) throw ParameterError("loop: at least one loop id is needed");
  for (const auto& l : loops) tooling::validateLoopId(l);
  SupervisorRules::validate();
  if (!initial_controller.empty()) tooling::validateIdentifier("initial-controller", initial_controller);
  requireInRange("u_max [1/min]", u_max, 1e-6, 1e3);
  model.validate();
}

SupervisorService::SupervisorService(const dds::ParticipantOptions& o, SupervisorConfig config)
    : config_(std::move(config)), identity_check_(!o.security_dir.empty()) {
  // The guard's model and actuator range are the loop's: the controllers clamp by the same rule.
  config_.peak_guard.model = config_.model;
  config_.peak_guard.limits = {0.0, config_.u_max};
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
  reply_out_ = std::make_unique<decltype(reply_out_)::element_type>(p, dds::topic::kReply, "reply_writer");
  auto& t = tooling::telemetry();
  for (const auto& id : config_.loops) {
    LoopState& l = loops_.try_emplace(id, id, config_).first->second;
    l.swaps_total =
        &t.counter("cstr_supervisor_swaps_total", "Swaps requested by an operator and published", {{"loop", id}});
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
  statuses_->readBatch([&](const cstr::msg::ControllerStatus& s, const dds::SampleMeta& info) {
    LoopState* l = loop(s.loop_id());
    if (l == nullptr) return;
    const auto discovered = l->sup.onStatus(
        ControllerReport{s.controller_id(), s.algorithm(), toCore(s.role()), s.strength(), s.epoch(), s.target_c_b()},
        info.first_read, info.instance_state == dds::InstanceState::Alive, steadySeconds(now));
    if (!info.first_read) return;
    auto& c = l->controllers[s.controller_id()];
    c.status = s;
    c.last_seen = now;
    status_writers_seen_.insert(info.writer);
    if (discovered) carryOut(*l, {*discovered});
  });
}

void SupervisorService::onMeasurement(const cstr::msg::Measurement& m, Clock::time_point now) {
  LoopState* l = loop(m.loop_id());
  if (l == nullptr) return;
  SupervisorActions actions;
  const auto kind = l->sup.onSample(PlantSample{m.seq(), m.wall_time_ns(), toCore(m.mode()), m.applied_controller(),
                                                m.u_applied(), m.setpoint(), m.c_af(), m.model_time(), m.c_b()},
                                    steadySeconds(now), actions);
  if (kind == SampleKind::Duplicate) return;
  // The swap's bump is measured against the input of the sample before (request_handler.cpp).
  l->has_prev = kind == SampleKind::Next;
  if (kind == SampleKind::Next) l->prev_u_applied = l->measurement->u_applied();
  l->measurement = m;
  carryOut(*l, actions);
  if (l->sup.decided() && !l->setpoint) {
    // The plant was not heard within the recovery window: its setpoint is the one to stand for.
    publishSetpoint(*l, m.setpoint(), config_.name + " (recovered)", 0);
    events_->raise(
        l->id, Severity::SEVERITY_INFO, "setpoint.recovered",
        "setpoint " + significant(m.setpoint()) + " mol/L taken from the plant at sample " + std::to_string(m.seq()),
        m.setpoint(), m.seq());
  }
  completeOnMeasurement(*l, now);
}

void SupervisorService::onEvent(const cstr::msg::Event& e) {
  if (e.code() == "historian.disk_full" && e.wall_time_ns() > last_storage_fault_wall_ns_) {
    last_storage_fault_wall_ns_ = e.wall_time_ns();  // the historian records every loop
    last_storage_fault_text_ = e.source() + ": " + e.text();
  }
  if (e.code() == "historian.silent" && e.wall_time_ns() > last_record_silence_wall_ns_) {
    last_record_silence_wall_ns_ = e.wall_time_ns();
    last_record_silence_text_ = e.source() + ": " + e.text();
  }
  LoopState* l = loop(e.loop_id());
  if (l == nullptr) return;
  l->events.push_back(e);
  while (l->events.size() > kMaxEvents) l->events.pop_front();
  if (e.code().rfind("command.refused", 0) == 0 && e.wall_time_ns() > l->last_refusal_wall_ns) {
    l->last_refusal_wall_ns = e.wall_time_ns();
    l->last_refusal_text = e.source() + ": " + e.text();
  }
  if (e.code() == "disturbance.refused" && e.source() != config_.name) refuseOnPlantEvent(*l, e);
  if (e.code() == "command.slew_limited" && e.wall_time_ns() > l->last_slew_wall_ns) {
    l->last_slew_wall_ns = e.wall_time_ns();
    l->last_slew_text = e.text();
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
    if (auto adopted =
            l->sup.onAnnouncement(EpochDecision{a.controller_id(), a.epoch(), a.requested_by(), a.reason(), {}}))
      carryOut(*l, {*adopted});
  }
  cstr::msg::Setpoint sp;
  dds::SampleMeta info;
  while (setpoint_in_->take(sp, &info)) {
    LoopState* l = loop(sp.loop_id());
    // Our own writes come back here too; they are in l->setpoint already.
    if (l == nullptr || info.writer == setpoint_out_->guid()) continue;
    // Only what the plant would apply (it checks the same, and alarms on the rest).
    const double caf = l->measurement ? l->measurement->c_af() : config_.model.caf_s;
    if (!std::isfinite(sp.value()) || !l->sup.reachable(caf).contains(sp.value())) continue;
    if (l->setpoint && *l->setpoint == sp.value()) continue;
    events_->raise(l->id, Severity::SEVERITY_INFO, "setpoint.adopted",
                   "setpoint C_B = " + significant(sp.value()) + " mol/L written by '" + sp.requested_by() + "' (was " +
                       (l->setpoint ? significant(*l->setpoint) : std::string("unknown")) +
                       "): another writer (a peer supervisor, a replay) set it, and the plant applies it",
                   sp.value(), l->measurement ? l->measurement->seq() : 0);
    l->setpoint = sp.value();
  }
  completeOnStatus(now);
  cstr::msg::Request r;
  dds::SampleMeta meta;
  while (requests_->take(r, &meta)) onRequest(r, meta, now);
}

// ---------------------------------------------------------------------------------------------
// Supervision

PassFacts SupervisorService::passFacts(const LoopState& l) const {
  return PassFacts{statuses_->status().matched.load(),
                   status_writers_seen_.size(),
                   l.events.size(),
                   dds::wallNowNs(),
                   l.last_refusal_wall_ns,
                   printable(l.last_refusal_text, 160),
                   l.last_slew_wall_ns,
                   printable(l.last_slew_text, 160),
                   last_storage_fault_wall_ns_,
                   printable(last_storage_fault_text_, 200),
                   last_record_silence_wall_ns_,
                   printable(last_record_silence_text_, 200)};
}

void SupervisorService::carryOut(LoopState& l, const SupervisorActions& actions) {
  std::string lost;  // a failover's lost controller: swaps to it can no longer complete
  std::string successor;
  bool followed = false;  // not lost: the plant kept applying the successor
  for (const auto& action : actions) {
    if (const auto* d = std::get_if<EpochDecision>(&action)) {
      publishActive(l, *d);
      if (!d->lost.empty()) {
        lost = d->lost;
        successor = d->controller;
        followed = d->reason == "followed";
      }
    } else if (const auto* e = std::get_if<SupervisorEvent>(&action)) {
      events_->raise(l.id, static_cast<Severity>(e->severity), e->code, e->text, e->value, e->sample);
    } else if (const auto* c = std::get_if<AlarmChange>(&action)) {
      announce(l, *c);
    } else if (const auto* sp = std::get_if<SetpointTaken>(&action)) {
      publishSetpoint(l, sp->value, config_.name + " (recovered)", 0);
    }
  }
  if (lost.empty()) return;
  for (const PendingRequest& q : book_.swapsTo(l.id, lost))
    reply(q.loop, q.client, q.request_id, msg::REPLY_REFUSED,
          followed ? "swap to '" + lost + "' abandoned: the plant kept applying '" + successor +
                         "', which the supervisor now follows"
                   : "swap to '" + lost + "' abandoned: it was lost before the plant applied it; failover to '" +
                         successor + "'");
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
      events_->raise(l.id, severity, "alarm.repeated", a.code + ": " + a.text + count, static_cast<double>(a.id),
                     a.sample);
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
        events_->raise(l.id, Severity::SEVERITY_INFO, "alarm.cleared", a.code + count, static_cast<double>(a.id),
                       a.sample);
      break;
  }
}

void SupervisorService::publishActive(LoopState& l, const EpochDecision& d) {
  cstr::msg::ActiveController a;
  a.loop_id(l.id);
  a.controller_id(d.controller);
  a.epoch(d.epoch);
  a.requested_by(d.by);
  a.reason(d.reason);
  a.wall_time_ns(dds::wallNowNs());
  if (d.reason == "swap") l.swaps_total->Increment();
  if (d.reason == "failover") l.failovers_total->Increment();
  if (!active_out_->write(a))
    events_->raise(l.id, Severity::SEVERITY_ALARM, "active.write_failed",
                   "could not publish active controller '" + d.controller + "' epoch " + std::to_string(d.epoch),
                   d.epoch);
}

void SupervisorService::publishSetpoint(LoopState& l, double value, const std::string& by, uint64_t request_id) {
  cstr::msg::Setpoint s;
  s.loop_id(l.id);
  s.value(value);
  s.requested_by(by);
  s.request_id(request_id);
  if (!setpoint_out_->write(s))
    events_->raise(l.id, Severity::SEVERITY_ALARM, "setpoint.write_failed",
                   "could not publish setpoint " + significant(value), value);
  l.setpoint = value;
}

void SupervisorService::run() {
  const double started_s = steadySeconds(Clock::now());
  for (auto& [id, l] : loops_) l.sup.start(started_s);
  for (const auto& [id, l] : loops_)
    events_->raise(id, Severity::SEVERITY_INFO, "supervisor.started",
                   config_.name + " supervising loop " + id + "; learning the state others hold for up to " +
                       significant(config_.recovery_window_s) + " s before deciding");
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
      const double now_s = steadySeconds(now);
      carryOut(l, l.sup.updateLiveness(now_s));
      if (!l.sup.decided()) {
        if (!l.sup.readyToDecide(now_s, passFacts(l))) continue;
        carryOut(l, l.sup.decideAtStart(now_s, passFacts(l)));
        std::vector<Asked> waiting;
        for (auto it = deferred_.begin(); it != deferred_.end();) {
          if (it->r.loop_id() == id) {
            waiting.push_back(std::move(*it));
            it = deferred_.erase(it);
          } else {
            ++it;
          }
        }
        for (const auto& a : waiting) onChecked(a, now);
      }
      carryOut(l, l.sup.supervise(now_s));
      carryOut(l, l.sup.updateAlarms(now_s, passFacts(l)));
      l.standing_alarms->Set(static_cast<double>(l.sup.alarms().standing().size()));
    }
    expirePending(now);
  }
  for (const PendingRequest& p : book_.takeAll())
    reply(p.loop, p.client, p.request_id, msg::REPLY_TIMEOUT, "the supervisor is shutting down; outcome unknown");
  for (const auto& [id, l] : loops_)
    events_->raise(id, Severity::SEVERITY_INFO, "supervisor.stopped",
                   config_.name + " stopped; active '" + l.sup.active() + "' epoch " + std::to_string(l.sup.epoch()));
  reply_out_->flush(dds::kShutdownFlush);  // the shutdown replies above
  events_->flush(dds::kShutdownFlush);
}

}  // namespace cstr::supervisor
