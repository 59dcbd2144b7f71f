#include "controller_service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cstr/number_text.hpp"
#include "cstr/ownership_strength.hpp"
#include "cstr/tuning_bounds.hpp"
#include "cstr/tuning_request.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"

namespace cstr::controller {

namespace {
cstr::msg::ControllerRole wireRole(ControlRole r) {
  return r == ControlRole::Active    ? cstr::msg::ROLE_ACTIVE
         : r == ControlRole::Standby ? cstr::msg::ROLE_STANDBY
                                     : cstr::msg::ROLE_FAULT;
}
}  // namespace

void ControllerServiceConfig::validate() const {
  tooling::validateIdentifier("id", id);
  if (loops.empty()) throw ParameterError("loops: at least one loop id is needed");
  for (const auto& l : loops) tooling::validateLoopId(l);
  requireInRange("priority", priority, 1, ownership::kMaxPriority);
  requireInRange("period [min]", period, 1e-4, 10.0);
  requireInRange("time_scale", time_scale, 1e-3, 1e4);
  requireInRange("deadline_periods", deadline_periods, 1.0, 1000.0);
  pairing.validate();
  if (!fault_unpaired.empty() && fault_unpaired != "commands" && fault_unpaired != "status")
    throw ParameterError("--fault-unpaired: '" + fault_unpaired + "' is not one of commands, status");
  control.validate();
  // A tuning the core knows to be unstable (or too close) never starts unless asked for by name.
  if (const auto verdict = TuningBounds{}.check(control, period); !verdict && !force_tuning)
    throw ParameterError(verdict.message + "; --force-tuning starts it anyway");
}

/// One reactor served by this process: its own control session (law, role), and status.
struct ControllerService::Loop {
  std::string id;
  ControllerConfig control;  // this loop's parameters (tuning is per loop and controller)
  ControlSession session;    // decides every sample (cstr/control_session.hpp); this file carries out
  uint64_t commands_sent = 0;
  bool recovering = false;  // the guard steers D back from past the yield peak (one event per episode)
  // Metrics (docs/operations.md): series looked up once, no lookup or allocation per sample.
  prometheus::Counter& commands_total;
  prometheus::Histogram& compute_seconds;
  tooling::StateGauge role_gauge;  // states in ControlRole order: standby, active, fault
  // Reused every sample and heartbeat: no allocation once the strings and the parameter list
  // have their size (the parameters change only when the loop is tuned).
  cstr::msg::Command command;
  cstr::msg::ControllerStatus status;

  Loop(std::string loop_id, const ControllerServiceConfig& c)
      : id(std::move(loop_id)),
        control(c.control),
        session(SessionConfig{c.id, c.period, c.deadline_periods}, makeController(control), reactorGuard(control)),
        commands_total(
            tooling::telemetry().counter("cstr_controller_commands_total", "Commands written", {{"loop", id}})),
        compute_seconds(tooling::telemetry().histogram(
            "cstr_controller_compute_duration_seconds", "Time the control session took to answer one sample",
            {1e-6, 2.5e-6, 5e-6, 1e-5, 2.5e-5, 5e-5, 1e-4, 2.5e-4, 5e-4, 1e-3, 1e-2}, {{"loop", id}})),
        role_gauge(tooling::telemetry().gaugeFamily("cstr_controller_role", "This controller's role (1 = current)"),
                   {{"loop", id}}, {"standby", "active", "fault"}, "role",
                   static_cast<std::size_t>(ControlRole::Standby)) {
    command.loop_id(id);
    command.controller_id(c.id);
    status.loop_id(id);
    status.controller_id(c.id);
    status.algorithm(std::string(session.controller().algorithm()));
    status.period(session.config().period);
    status.deadline_periods(session.config().deadline_periods);
    status.last_request_ok(true);
  }
};

ControllerService::ControllerService(const dds::ParticipantOptions& o, ControllerServiceConfig config)
    : config_(std::move(config)),
      dds_options_(o),
      plant_pairing_(config_.pairing),
      supervisor_pairing_(config_.pairing) {
  config_.validate();
  for (const auto& id : config_.loops) {
    loops_.push_back(std::make_unique<Loop>(id, config_));
    if (!by_id_.emplace(id, loops_.back().get()).second) throw ParameterError("loop '" + id + "' is listed twice");
    refreshParameters(*loops_.back());
  }
  strength_ = config_.priority;
  join(config_.fault_unpaired);
}

void ControllerService::join(const std::string& unpaired) {
  // Anew: the endpoints go before the participant that holds them. The loops' sessions, roles
  // and epochs are not DDS's and stay; the command writer starts at the strength in force.
  tuning_.reset();
  active_.reset();
  measurements_.reset();
  status_.reset();
  commands_.reset();
  events_.reset();
  participant_.reset();
  // The state writers' discovery tells whether the supervisor we heard from is still there.
  participant_ =
      std::make_unique<dds::Participant>(dds_options_, std::vector<std::string>{dds::topic::kActiveController});
  events_ = std::make_unique<dds::EventLog>(*participant_, config_.id);
  const double wall = config_.period / config_.time_scale;
  const double deadline = wall * config_.deadline_periods;
  const double lease = wall * dds::commandLeasePeriods(config_.deadline_periods);
  auto topic = [&](const char* name, const char* fault) {
    return name + std::string(unpaired == fault ? "/unpaired" : "");
  };
  const std::string command_topic = topic(dds::topic::kCommand, "commands");
  // A new process starts as standby: a restarted controller must not take ownership back on its
  // own. A rejoin keeps the strength its roles give it.
  commands_ = std::make_unique<dds::Writer<cstr::msg::Command>>(
      *participant_, command_topic, "command_writer",
      dds::EndpointQos{.deadline_s = deadline,
                       .lease_s = lease,
                       .heartbeat_s = dds::controlHeartbeatSeconds(wall),
                       .strength = static_cast<uint32_t>(strength_)});
  status_ = std::make_unique<dds::Writer<cstr::msg::ControllerStatus>>(
      *participant_, topic(dds::topic::kControllerStatus, "status"), "status_writer");
  measurements_ = std::make_unique<dds::Reader<cstr::msg::Measurement>>(*participant_, dds::topic::kMeasurement,
                                                                        "measurement_reader", &wakeup_,
                                                                        dds::EndpointQos{.deadline_s = deadline});
  active_ = std::make_unique<dds::Reader<cstr::msg::ActiveController>>(*participant_, dds::topic::kActiveController,
                                                                       "state_reader", &wakeup_);
  tuning_ =
      std::make_unique<dds::Reader<cstr::msg::Tuning>>(*participant_, dds::topic::kTuning, "request_reader", &wakeup_);
  const size_t n = loops_.size();
  dds::requireInstances(*commands_, "command_writer", n);
  dds::requireInstances(*status_, "status_writer", n);
  dds::requireInstances(*measurements_, "measurement_reader", n);
  dds::requireInstances(*active_, "state_reader", n);
  dds::requireInstances(*tuning_, "request_reader", n);
  tooling::telemetry().watchEndpoints(participant_->endpointTotals());
}

void ControllerService::checkPairing(Clock::time_point now) {
  const double t = std::chrono::duration<double>(now.time_since_epoch()).count();
  // Heard: a measurement within three sample periods (at least 1 s): a plant that is late or
  // stopped is no pairing lost.
  const double period_s = config_.period / config_.time_scale;  // [wall s]
  const auto window = std::chrono::duration<double>(std::max(1.0, 3.0 * period_s));
  const bool plant_heard = plant_ && now - plant_heard_at_ < window;
  if (plant_pairing_.update(t, plant_heard, plant_ && commands_->peers().with(*plant_))) {
    const double lasted = plant_pairing_.oneWayFor(t);
    plant_pairing_.rejoined();
    rejoin("the plant's measurements arrive, but its command reader has not matched our command writer for " +
           significant(lasted, 3) + " s");
    return;
  }
  // The supervisor: its state writer still discovered (it lives), our status unmatched by it.
  const bool supervisor_heard = supervisor_ && participant_->writers().lookup(*supervisor_).strength.has_value();
  if (supervisor_pairing_.update(t, supervisor_heard,
                                 supervisor_ && status_->peers().with(dds::participantOf(*supervisor_)))) {
    const double lasted = supervisor_pairing_.oneWayFor(t);
    supervisor_pairing_.rejoined();
    rejoin("the supervisor's state arrives, but its status reader has not matched our status writer for " +
           significant(lasted, 3) + " s");
  }
}

void ControllerService::rejoin(const std::string& what) {
  const std::string why =
      what + " (a key exchange Fast DDS never completed): it cannot hear us; making the participant anew";
  spdlog::warn("{}: {}", config_.id, why);
  join("");
  ++rejoins_;
  plant_.reset();  // heard again through the new participant
  supervisor_.reset();
  events_->raise(loops_.front()->id, cstr::msg::SEVERITY_WARNING, "controller.rejoined", config_.id + ": " + why,
                 static_cast<double>(rejoins_));
  for (auto& l : loops_) publishStatus(*l);
}

ControllerService::~ControllerService() = default;

ControllerService::Loop* ControllerService::find(const std::string& loop_id) {
  const auto it = by_id_.find(loop_id);
  return it == by_id_.end() ? nullptr : it->second;
}

void ControllerService::updateStrength(Loop& changed) {
  // Strength is a writer's QoS and one writer serves every loop (cstr::WriterStrength).
  WriterStrength rule(config_.priority);
  for (const auto& l : loops_) rule.add(l->session.ownership());
  const int32_t strength = rule.value();
  if (strength == strength_) return;
  if (!commands_->setStrength(strength))
    events_->raise(changed.id, cstr::msg::SEVERITY_ALARM, "controller.strength_failed",
                   "could not set ownership strength " + std::to_string(strength), strength);
  strength_ = strength;
}

void ControllerService::setRole(Loop& l, const RoleChange& change) {
  l.role_gauge.set(static_cast<std::size_t>(change.after));
  updateStrength(l);
  if (change.changed()) {
    const std::string_view before = toString(change.before), after = toString(change.after);
    spdlog::info("{} [{}]: {} -> {} ({}), strength {}", config_.id, l.id, before, after, change.why, strength_);
    events_->raise(l.id, cstr::msg::SEVERITY_INFO, "controller." + std::string(after),
                   config_.id + " is " + std::string(after) + ": " + change.why, strength_, change.last_seq);
  }
  publishStatus(l, change.last_seq, change.last_u);  // as the loop stood when the change was made
}

void ControllerService::onActiveController(Loop& l, const cstr::msg::ActiveController& a) {
  if (auto change = l.session.onEpoch(a.epoch(), a.controller_id(), a.reason())) setRole(l, *change);
}

void ControllerService::onMeasurement(Loop& l, const cstr::msg::Measurement& m) {
  const auto computing = Clock::now();
  const Answer a = l.session.onSample(Sample{m.seq(), m.model_time(), m.setpoint(), m.c_b(), m.c_a(), m.u_applied(),
                                             m.applied_command_seq(), m.applied_controller(),
                                             m.mode() == cstr::msg::PLANT_NORMAL, m.c_af()});
  l.compute_seconds.Observe(std::chrono::duration<double>(Clock::now() - computing).count());
  if (a.reactivating == Activation::PlantRestart)
    spdlog::warn("{} [{}]: plant sequence went back from {} to {}; re-activating", config_.id, l.id, a.previous_seq,
                 m.seq());
  else if (a.reactivating == Activation::Silence)
    spdlog::warn("{} [{}]: no measurement for {} min of model time; re-activating", config_.id, l.id, a.silence);
  reportGuard(l, a, m.seq());
  for (const auto& change : a.roles) {
    if (change.after == ControlRole::Fault)
      events_->raise(l.id, cstr::msg::SEVERITY_CRITICAL, "controller.fault", change.why, 0.0, m.seq());
    setRole(l, change);
  }
  if (!a.command) return;
  auto& c = l.command;
  c.answers_seq(m.seq());
  c.u(a.u);
  c.epoch(l.session.ownership().epoch());
  c.active(l.session.role() == ControlRole::Active);
  c.measurement_wall_ns(m.wall_time_ns());
  c.wall_time_ns(dds::wallNowNs());
  commands_->write(c);
  l.commands_total.Increment();
  ++l.commands_sent;
  ++commands_sent_;
}

void ControllerService::reportGuard(Loop& l, const Answer& a, uint64_t seq) {
  // One event per episode, from the controller in charge: the supervisor's loop.past_peak and
  // setpoint.unreachable alarms stand meanwhile.
  const bool recovering = a.capped && a.peak && a.peak->recovering() && l.session.role() == ControlRole::Active;
  if (recovering && !l.recovering) {
    spdlog::warn("{} [{}]: D = {} 1/min is past the guard's limit {} (yield peak D* = {}); steering back", config_.id,
                 l.id, a.peak->u_cap, a.peak->u_limit, a.peak->d_peak);
    events_->raise(l.id, cstr::msg::SEVERITY_WARNING, "guard.recovering",
                   config_.id + ": D is past the yield peak's guard (" + significant(a.peak->u_limit, 4) +
                       " 1/min, D* = " + significant(a.peak->d_peak, 4) + " 1/min at C_Af = " +
                       significant(a.peak->caf, 4) + " mol/L); steering back to the low branch at " +
                       significant(l.session.peakGuardRules()->recovery_rate, 3) + " 1/min per min",
                   a.peak->u_cap, seq);
  }
  if (a.kind == Answer::Kind::Answered) l.recovering = recovering;
}

void ControllerService::onTuning(Loop& l, const cstr::msg::Tuning& t) {
  if (t.controller_id() != config_.id) return;
  auto& s = l.status;
  s.last_request_id(t.request_id());
  try {
    // What the request means (cstr/tuning_request.hpp), planned on a copy: on any error nothing
    // changes. The stability bounds refuse it unless the operator forces it, and then the event
    // the audit lists says so.
    std::vector<RequestedParameter> request;
    for (const auto& p : t.parameters()) request.push_back({p.name(), p.value(), p.text()});
    const TuningPlan plan = planTuning(l.control, request, config_.period);
    const TuningVerdict& verdict = plan.verdict;
    if (!verdict && !t.force()) throw ParameterError(verdict.message + "; cstrctl tune --force applies it anyway");
    if (const auto refused = l.session.retune(plan.changes); !refused.empty())
      throw ParameterError(refused.front().second);
    l.control = plan.config;
    s.last_request_ok(true);
    s.last_request_message("applied " + std::to_string(t.parameters().size()) + " parameter(s)" +
                           (verdict ? std::string() : " (forced: " + verdict.message + ")"));
    events_->raise(l.id, verdict ? cstr::msg::SEVERITY_INFO : cstr::msg::SEVERITY_WARNING,
                   verdict ? "tune.applied" : "tune.forced", config_.id + ": " + s.last_request_message(), 0.0,
                   l.session.lastSeq());
  } catch (const std::exception& e) {
    s.last_request_ok(false);
    s.last_request_message(e.what());
    events_->raise(l.id, cstr::msg::SEVERITY_WARNING, "tune.refused", config_.id + ": " + e.what(), 0.0,
                   l.session.lastSeq());
  }
  refreshParameters(l);
  publishStatus(l);
}

void ControllerService::refreshParameters(Loop& l) {
  auto& list = l.status.parameters();
  list.clear();
  for (const auto& [name, value] : l.session.controller().parameters()) {
    cstr::msg::Parameter p;
    p.name(name);
    p.value(value);
    list.push_back(std::move(p));
  }
}

void ControllerService::publishStatus(Loop& l) { publishStatus(l, l.session.lastSeq(), l.session.lastU()); }

void ControllerService::publishStatus(Loop& l, uint64_t last_seq, double last_u) {
  auto& s = l.status;
  s.role(wireRole(l.session.role()));
  s.epoch(l.session.ownership().epoch());
  s.strength(strength_);
  s.last_answered_seq(last_seq);
  s.last_u(last_u);
  s.commands_sent(l.commands_sent);
  s.target_c_b(l.session.controller().economicTarget().value_or(std::numeric_limits<double>::quiet_NaN()));
  const auto forecast = l.session.controller().forecast();
  s.forecast_seq(l.session.lastSeq());
  s.forecast_from(l.session.lastModelTime());
  s.forecast_step(forecast.step);
  s.forecast_c_b().assign(forecast.c_b.begin(), forecast.c_b.end());
  s.wall_time_ns(dds::wallNowNs());
  status_->write(s);
}

void ControllerService::takeMeasurements() {
  // Batches, not take_next_sample: Fast DDS 2.9 starts every take_next_sample from the first
  // instance and checks each sample it passes with a gettid system call, so one sample at a time
  // cost O(loops) each; at 1000 loops that was 97 % of this thread. A batch is one pass. The
  // samples are loaned (Fast DDS reuses them), not copied.
  measurements_->takeBatches([this](const auto& batch) {
    if (batch.size() > 0) {  // who the plant is, for checkPairing: one look per batch
      dds::SampleMeta meta;
      batch.meta(batch.size() - 1, meta);
      plant_ = dds::participantOf(meta.writer);
      plant_heard_at_ = Clock::now();
    }
    auto answer = [&](std::size_t i) {
      if (!batch.valid(i)) return;
      if (Loop* l = find(batch[i].loop_id())) onMeasurement(*l, batch[i]);
    };
    const std::size_t n = batch.size();
    // A batch comes grouped by instance (loop), oldest first within each. Every other sample
    // period the loops are answered in reverse order, each loop's samples still oldest first:
    // the command writer's deadline bookkeeping costs O(loops) whenever it writes the instance
    // written longest ago (see the plant's publishAll), so a fixed order is O(loops^2).
    if (n == 0 || batch[0].seq() % 2 == 0) {
      for (std::size_t i = 0; i < n; ++i) answer(i);
    } else {
      for (std::size_t end = n; end > 0;) {
        std::size_t begin = end - 1;
        while (begin > 0 && batch.sameInstance(begin - 1, end - 1)) --begin;
        for (std::size_t i = begin; i < end; ++i) answer(i);
        end = begin;
      }
    }
  });
}

ControllerCounters ControllerService::run() {
  const auto& first = *loops_.front();
  const std::string algorithm(first.session.controller().algorithm());
  const std::string where =
      loops_.size() == 1 ? "loop " + first.id
                         : std::to_string(loops_.size()) + " loops (" + first.id + " .. " + loops_.back()->id + ")";
  spdlog::info("{}: {} on {}, standby priority {}", config_.id, algorithm, where, config_.priority);
  // One start and one stop event per process (as the plant does), on its first loop.
  events_->raise(first.id, cstr::msg::SEVERITY_INFO, "controller.started",
                 config_.id + " (" + algorithm + ") started as standby on " + where);
  for (auto& l : loops_) publishStatus(*l);
  // Every loop's status once per heartbeat, in up to 10 batches spread over it, so that many
  // loops neither publish in one burst nor wake this thread once per loop.
  const size_t batches = std::min<size_t>(loops_.size(), 10);
  const auto batch_period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(config_.heartbeat_s / static_cast<double>(batches)));
  size_t batch = 0;
  auto next_status = Clock::now() + batch_period;
  cstr::msg::ActiveController a;
  dds::SampleMeta a_meta;
  cstr::msg::Tuning t;
  while (!tooling::stopRequested()) {
    tooling::telemetry().alive();  // READY=1, watchdog, health file: a stuck loop stops them
    wakeup_.waitUntil(next_status);
    // Role first, so the answer to a measurement already carries the new epoch.
    while (active_->take(a, &a_meta))
      if (Loop* l = find(a.loop_id())) {
        supervisor_ = a_meta.writer;
        onActiveController(*l, a);
      }
    while (tuning_->take(t))
      if (Loop* l = find(t.loop_id())) onTuning(*l, t);
    takeMeasurements();
    if (const auto now = Clock::now(); now >= next_status) {
      for (size_t i = batch; i < loops_.size(); i += batches) publishStatus(*loops_[i]);
      batch = (batch + 1) % batches;
      next_status += batch_period;
      if (next_status < now) next_status = now + batch_period;  // after a stall, no burst
      checkPairing(now);
    }
  }
  ControllerCounters counters;
  counters.commands_sent = commands_sent_;
  counters.rejoins = rejoins_;
  counters.measurement_deadline_missed = measurements_->status().deadline_missed.load();
  counters.measurement_samples_lost = measurements_->status().samples_lost.load();
  events_->raise(first.id, cstr::msg::SEVERITY_INFO, "controller.stopped",
                 config_.id + " stopped after " + std::to_string(commands_sent_) + " commands");
  spdlog::info("{}: stopped after {} commands on {} loop(s); measurement deadline missed {} times, {} lost", config_.id,
               commands_sent_, loops_.size(), counters.measurement_deadline_missed, counters.measurement_samples_lost);
  events_->flush(dds::kShutdownFlush);
  return counters;
}

void ControllerService::writeStats(const std::string& file, const ControllerCounters& counters) const {
  std::ofstream f(file);
  f << nlohmann::json{{"loops", config_.loops.size()},
                      {"commands_sent", counters.commands_sent},
                      {"measurement_deadline_missed", counters.measurement_deadline_missed},
                      {"measurement_samples_lost", counters.measurement_samples_lost},
                      {"rejoins", counters.rejoins}}
           .dump(2)
    << '\n';
  if (!f) throw std::runtime_error("cannot write stats file '" + file + "'");
}

}  // namespace cstr::controller
