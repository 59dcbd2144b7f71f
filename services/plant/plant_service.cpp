#include "plant_service.hpp"

#include <spdlog/spdlog.h>

#include <cctype>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "cstr/dds/wire_names.hpp"
#include "cstr/event_throttle.hpp"
#include "cstr/identifiers.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"
#include "cstr/feed_in_force.hpp"
#include "cstr/feed_range.hpp"
#include "cstr/simulated_field_io.hpp"

namespace cstr::plant {

using Clock = std::chrono::steady_clock;
using cstr::msg::Severity;

namespace {
// An id from a sample, fit to quote in an event: printable ASCII, at most 40 characters.
std::string printableId(const std::string& id) { return cstr::printable(id, 40); }
}  // namespace

void PlantConfig::validate() const {
  if (loops.empty()) throw ParameterError("loops: at least one loop id is needed");
  for (const auto& l : loops) tooling::validateLoopId(l);
  requireInRange("period [min]", period, 1e-4, 10.0);
  requireInRange("time_scale [model min per wall s]", time_scale, 1e-3, 1e4);
  requirePositive("lockstep_timeout", lockstep_timeout);
  requireNonNegative("duration", duration);
  requireInRange("deadline_periods", deadline_periods, 1.0, 1000.0);
  requireInRange("handover_samples", handover_samples, 1, 1000);
  limits.validate();
  requireInRange("safe_input", safe_input, limits.u_min, limits.u_max);
  requireInRange("max_slew [1/min per sample]", max_slew, 0.0, limits.u_max - limits.u_min);
  requireInRange("fault_ignore_epoch_periods", fault_ignore_epoch_periods, 0, 1'000'000);
  // A device runs in its own time: lock-step would wait for commands while its process moves on.
  if (field_io && lockstep) throw ParameterError("lockstep: not with a field device (--io modbus); allowed: off");
  model.validate();
  cvode.validate();
  if (setpoint != 0.0) {
    const auto r = reachableSet(model, model.caf_s, std::max(0.0, limits.u_min), limits.u_max);
    if (!r.contains(setpoint))
      throw ParameterError(formatRangeError(
          "setpoint", setpoint,
          "[" + std::to_string(r.cb_lo) + ", " + std::to_string(r.cb_hi) + "] (the reachable steady states)"));
  }
}

struct PlantService::Loop {
  std::string id;
  std::unique_ptr<FieldIo> io;  // the simulator or a device: read once per sample, written once
  FieldReading reading;         // the process at the sample last read; published only when good
  CommandGate gate;
  PlantArbiter arbiter;  // who commands, when to hold, when fail-safe: counted in samples
  double setpoint;
  FeedInForce feed;            // C_Af in force: a disturbance's, or the device's measurement
  double u_applied;            // held over the interval that just ended
  std::string applied_by;      // "" in fail-safe or before the first command
  std::string last_commander;  // who supplied the last applied command, kept through fail-safe
  uint64_t applied_seq = 0;
  cstr::msg::PlantMode mode = cstr::msg::PLANT_STARTING;
  RoundTripClock round_trip;         // send stamps for the loop-latency benchmark
  RoundTripClock sensed_to_taken;    // read-start stamps: sensor to command taken (e2e benchmark)
  RoundTripClock sensed_to_written;  // the same stamps: sensor to actuator
  bool ever_commanded = false;
  uint32_t fault_left = 0;  // --fault-ignore-epoch-periods: samples the previous owner still has
  bool fault_active = false;
  cstr::msg::Measurement msg;  // reused every sample: no allocation once the strings have grown
  EventThrottle refusals;      // refused, not entitled, slew-limited: one event per code and second
  // Metrics (docs/operations.md): series looked up once, one atomic add per sample.
  prometheus::Counter& samples_total;
  prometheus::Counter& failsafe_total;
  prometheus::Counter& not_entitled_total;  // commands from writers the epoch does not entitle
  prometheus::Counter& slew_limited_total;
  tooling::StateGauge mode_gauge;  // states in PlantMode order: normal, failsafe, starting

  Loop(std::string loop_id, const PlantConfig& c)
      : id(loop_id),
        io(c.field_io ? c.field_io(loop_id)
                      : std::make_unique<SimulatedFieldIo>(c.model, steadyState(c.model, c.model.d_s, c.model.caf_s),
                                                           c.period, c.cvode)),
        reading(io->read()),
        gate(loop_id, c.limits),
        arbiter(ArbiterRules{static_cast<uint32_t>(c.handover_samples),
                             static_cast<uint32_t>(std::ceil(c.deadline_periods - 1e-9)), c.lockstep}),
        setpoint(c.setpoint != 0.0 ? c.setpoint : steadyState(c.model, c.model.d_s, c.model.caf_s).cb),
        feed(c.model.caf_s, io->measuresFeed()),
        u_applied(c.model.d_s),
        samples_total(tooling::telemetry().counter("cstr_plant_samples_total", "Samples integrated and published",
                                                   {{"loop", id}})),
        failsafe_total(tooling::telemetry().counter("cstr_plant_failsafe_samples_total",
                                                    "Samples the plant held its fail-safe input", {{"loop", id}})),
        not_entitled_total(tooling::telemetry().counter(
            "cstr_plant_commands_not_entitled_total",
            "Commands ignored: their writer's strength or certificate is not what the supervisor's epoch entitles",
            {{"loop", id}})),
        slew_limited_total(tooling::telemetry().counter("cstr_plant_slew_limited_samples_total",
                                                        "Samples whose change of D the slew limit clipped",
                                                        {{"loop", id}})),
        mode_gauge(tooling::telemetry().gaugeFamily("cstr_plant_mode", "The plant's mode of the loop (1 = current)"),
                   {{"loop", id}},
                   {std::string(dds::wire::name(cstr::msg::PLANT_NORMAL)),
                    std::string(dds::wire::name(cstr::msg::PLANT_FAILSAFE)),
                    std::string(dds::wire::name(cstr::msg::PLANT_STARTING))},
                   "mode", cstr::msg::PLANT_STARTING) {
    msg.loop_id(id);
    feed.measure(reading.c_af);
  }
};

PlantService::PlantService(const dds::ParticipantOptions& o, PlantConfig config)
    : config_(std::move(config)),
      latency_(config_.latency_capacity),
      sensor_to_command_(config_.e2e_capacity),
      sensor_to_actuator_(config_.e2e_capacity) {
  config_.validate();
  // Who writes commands, at what strength, with which certificate (PlantArbiter's entitlement).
  participant_ = std::make_unique<dds::Participant>(o, std::vector<std::string>{dds::topic::kCommand});
  events_ = std::make_unique<dds::EventLog>(*participant_, o.name);
  const double wall = config_.wallPeriodSeconds();
  const double deadline = wall * config_.deadline_periods;
  // Ownership must move to a standby before the fail-safe deadline runs out, so a failover is
  // not also a fail-safe episode: the writers' lease is one period shorter than the deadline.
  const double lease = wall * dds::commandLeasePeriods(config_.deadline_periods);
  measurement_ = std::make_unique<dds::Writer<cstr::msg::Measurement>>(
      *participant_, dds::topic::kMeasurement, "measurement_writer",
      dds::EndpointQos{.deadline_s = deadline, .heartbeat_s = dds::controlHeartbeatSeconds(wall)});
  commands_ =
      std::make_unique<dds::Reader<cstr::msg::Command>>(*participant_, dds::topic::kCommand, "command_reader", &wakeup_,
                                                        dds::EndpointQos{.deadline_s = deadline, .lease_s = lease});
  setpoints_ = std::make_unique<dds::Reader<cstr::msg::Setpoint>>(*participant_, dds::topic::kSetpoint, "state_reader",
                                                                  &wakeup_);
  disturbances_ = std::make_unique<dds::Reader<cstr::msg::Disturbance>>(*participant_, dds::topic::kDisturbance,
                                                                        "state_reader", &wakeup_);
  // Durable: a plant that starts after the supervisor, or outlives it, still knows who it named.
  authority_ = std::make_unique<dds::Reader<cstr::msg::ActiveController>>(*participant_, dds::topic::kActiveController,
                                                                          "state_reader", &wakeup_);
  const size_t n = config_.loops.size();
  dds::requireInstances(*measurement_, "measurement_writer", n);
  dds::requireInstances(*commands_, "command_reader", n);
  dds::requireInstances(*setpoints_, "state_reader", n);
  dds::requireInstances(*disturbances_, "state_reader", n);
  dds::requireInstances(*authority_, "state_reader", n);
  for (const auto& id : config_.loops) {
    auto loop = std::make_unique<Loop>(id, config_);
    // With DDS Security, a command's controller_id must be its certificate's subject.
    loop->arbiter.requireSubjects(!o.security_dir.empty());
    loops_.emplace(id, std::move(loop));
  }
  tooling::telemetry().watchEndpoints(participant_->endpointTotals());
}

PlantService::~PlantService() = default;

void PlantService::refuse(Loop* l, const std::string& loop_id, CommandVerdict v, double u, const std::string& who) {
  ++counters_.refused;
  const std::string code = "command.refused." + std::string(toString(v));
  if (l == nullptr) {
    // Another plant may host that loop: tell once per loop id, then only count. A writer can
    // invent loop ids without end, so only the first kMaxForeignLoops are told and counted one by
    // one; the rest share one counter (and one event).
    constexpr std::size_t kMaxForeignLoops = 64;
    auto f = foreign_loops_.find(loop_id);
    if (f == foreign_loops_.end() && foreign_loops_.size() >= kMaxForeignLoops) {
      if (foreign_overflow_++ == 0)
        events_->raise(loops_.begin()->first, cstr::msg::SEVERITY_WARNING, code,
                       "commands for more than " + std::to_string(kMaxForeignLoops) +
                           " loop ids this plant does not host; further ids are only counted",
                       u);
      return;
    }
    if (f == foreign_loops_.end()) {
      f = foreign_loops_.emplace(loop_id, 0).first;
      // The event goes under that loop id only if it is one (it is the event's DDS key).
      bool valid = true;
      try {
        tooling::validateLoopId(loop_id);
      } catch (const ParameterError&) {
        valid = false;
      }
      events_->raise(valid ? loop_id : loops_.begin()->first, cstr::msg::SEVERITY_WARNING, code,
                     "command from '" + printableId(who) + "' for loop '" + printableId(loop_id) +
                         "', which this plant does not host",
                     u);
    }
    ++f->second;
    return;
  }
  const auto count = l->refusals.occur(code, Clock::now());
  if (!count) return;
  std::string why;
  switch (v) {
    case CommandVerdict::NotFinite: why = "u is not a finite number"; break;
    case CommandVerdict::OutOfRange:
      why = "u = " + std::to_string(u) + " is outside [" + std::to_string(l->gate.limits().u_min) + ", " +
            std::to_string(l->gate.limits().u_max) + "] 1/min";
      break;
    case CommandVerdict::Stale: why = "it answers a sample older than the command last applied"; break;
    case CommandVerdict::BadSource: why = std::string("controller_id is not ") + kIdentifierRule; break;
    default: why = std::string(toString(v));
  }
  // Stale answers also occur legitimately while ownership moves between writers: a warning.
  events_->raise(
      l->id, v == CommandVerdict::Stale ? cstr::msg::SEVERITY_WARNING : cstr::msg::SEVERITY_ALARM, code,
      "refused command from '" + printableId(who) + "': " + why + " (" + std::to_string(*count) + " since last report)",
      u, seq_);
}

void PlantService::notEntitled(Loop& l, const cstr::msg::Command& c, const dds::WriterGuid& guid,
                               const CommandWriter& w, const OfferVerdict& v) {
  ++counters_.not_entitled;
  l.not_entitled_total.Increment();
  if (!v.alarm) return;  // may resolve itself in the next samples (PlantArbiter::kQuietSamples)
  const std::string code = "command.refused." + std::string(toString(v.entitlement));
  const auto count = l.refusals.occur(code, Clock::now());
  if (!count) return;
  // Names the writer as discovery and the certificate know it, not only as it names itself.
  std::string who = "writer " + dds::WriterDirectory::text(guid) +
                    (w.subject ? " (certificate CN=" + printableId(*w.subject) + ")" : "") + " as '" +
                    printableId(c.controller_id()) + "'";
  std::string why;
  switch (v.entitlement) {
    case Entitlement::StrengthAbove:
      why = "ownership strength " + std::to_string(w.strength.value_or(0)) + " is above the " +
            std::to_string(v.allowed_strength) + " that epoch " + std::to_string(l.arbiter.authorityEpoch()) +
            (l.arbiter.named().empty() ? "" : " (naming '" + l.arbiter.named() + "')") + " allows it";
      break;
    case Entitlement::Impersonation: why = "its certificate does not name that controller"; break;
    case Entitlement::AheadOfEpoch:
      why = "it claims epoch " + std::to_string(c.epoch()) +
            ", which the supervisor has not published (newest: " + std::to_string(l.arbiter.authorityEpoch()) + ")";
      break;
    case Entitlement::Undiscovered: why = "discovery never reported its writer"; break;
    case Entitlement::Entitled: break;
  }
  events_->raise(l.id, cstr::msg::SEVERITY_ALARM, code,
                 "ignored commands from " + who + ": " + why + " (" + std::to_string(*count) + " since last report)",
                 c.u(), seq_);
}

void PlantService::handleCommand(const cstr::msg::Command& c, const dds::SampleMeta& meta) {
  auto it = loops_.find(c.loop_id());
  Loop* l = it == loops_.end() ? nullptr : it->second.get();
  CommandVerdict v = l ? l->gate.check(c.loop_id(), c.u(), c.answers_seq()) : CommandVerdict::WrongLoop;
  if (l != nullptr && v != CommandVerdict::WrongLoop) {
    try {
      tooling::validateIdentifier("controller_id", c.controller_id());
    } catch (const ParameterError&) {
      v = CommandVerdict::BadSource;
    }
  }
  if (v != CommandVerdict::Accept) {
    // One sample behind is what a new owner's first answer looks like while ownership moves
    // between writers: drop it quietly. Older answers are reported as stale.
    if (v == CommandVerdict::Stale && l != nullptr && c.answers_seq() + 1 >= l->applied_seq) {
      ++counters_.late_dropped;
      return;
    }
    refuse(l, c.loop_id(), v, c.u(), c.controller_id());
    return;
  }
  // Commands answering a sample we have not published yet cannot be genuine.
  if (c.answers_seq() > seq_) {
    refuse(l, c.loop_id(), CommandVerdict::Stale, c.u(), c.controller_id());
    return;
  }
  const dds::WriterGuid& guid = meta.writer;
  const dds::WriterIdentity identity = participant_->writers().lookup(guid);
  const CommandWriter writer{identity.strength, identity.subject};  // no allocation: the CN is short
  const OfferVerdict offered =
      l->arbiter.offer(CommandOffer{c.controller_id(), c.answers_seq(), c.u(), c.epoch(), c.active(), writer});
  if (offered.entitlement != Entitlement::Entitled) {
    notEntitled(*l, c, guid, writer, offered);
    return;
  }
  if (Clock::duration rtt{}; l->round_trip.answered(c.answers_seq(), Clock::now(), rtt)) latency_.record(rtt);
  if (Clock::duration e2e{}; l->sensed_to_taken.answered(c.answers_seq(), Clock::now(), e2e))
    sensor_to_command_.record(e2e);
}

void PlantService::collectInputs() {
  // The supervisor's epochs first: a command of the epoch just published is then entitled.
  cstr::msg::ActiveController a;
  while (authority_->take(a))
    if (auto it = loops_.find(a.loop_id()); it != loops_.end()) {
      try {
        tooling::validateIdentifier("controller_id", a.controller_id());
      } catch (const ParameterError&) {
        continue;  // not a controller the plant could ever apply
      }
      it->second->arbiter.onAuthority(a.epoch(), a.controller_id());
    }
  // In loaned batches: take_next_sample rescans the reader from its first instance on every
  // call, O(loops) per command.
  commands_->takeBatch([this](const cstr::msg::Command& c, const dds::SampleMeta& meta) { handleCommand(c, meta); });
  cstr::msg::Setpoint s;
  while (setpoints_->take(s)) {
    auto it = loops_.find(s.loop_id());
    if (it == loops_.end()) continue;
    // The supervisor checks the same; a writer that bypasses it must not make the controllers
    // chase a C_B no input can hold (they would saturate the reactor's input for good).
    const ReachableSet reach = reachableSet(config_.model, it->second->feed.value(),
                                            std::max(0.0, config_.limits.u_min), config_.limits.u_max);
    if (!std::isfinite(s.value()) || !reach.contains(s.value())) {
      events_->raise(s.loop_id(), cstr::msg::SEVERITY_ALARM, "setpoint.refused",
                     "setpoint " + std::to_string(s.value()) + " mol/L from '" + s.requested_by().substr(0, 40) +
                         "' is not a reachable C_B; allowed: [" + std::to_string(reach.cb_lo) + ", " +
                         std::to_string(reach.cb_hi) + "] mol/L at C_Af = " + std::to_string(it->second->feed.value()),
                     s.value());
      continue;
    }
    if (it->second->setpoint != s.value())
      events_->raise(s.loop_id(), cstr::msg::SEVERITY_INFO, "setpoint.applied",
                     "setpoint " + std::to_string(s.value()) + " mol/L from " + s.requested_by(), s.value(), seq_ + 1);
    it->second->setpoint = s.value();
  }
  cstr::msg::Disturbance d;
  while (disturbances_->take(d)) {
    auto it = loops_.find(d.loop_id());
    if (it == loops_.end()) continue;
    Loop& l = *it->second;
    switch (l.feed.request(d.c_af())) {
      case FeedInForce::Verdict::OutOfRange:
        events_->raise(d.loop_id(), cstr::msg::SEVERITY_ALARM, "disturbance.refused",
                       "C_Af = " + std::to_string(d.c_af()) + " is outside " + cstr::feedConcentrationRange(),
                       d.c_af());
        break;
      case FeedInForce::Verdict::Measured:
        // An analyser's reading is the world's feed: a request cannot change it, and publishing
        // it as the C_Af in force would be a lie to the controllers and the audit.
        events_->raise(d.loop_id(), cstr::msg::SEVERITY_WARNING, "disturbance.refused",
                       "C_Af = " + std::to_string(d.c_af()) + " mol/L from " + printableId(d.requested_by()) +
                           " refused: the feed is measured by the device (" + l.io->source() + "); C_Af in force " +
                           std::to_string(l.feed.value()) + " mol/L",
                       d.c_af(), seq_ + 1);
        break;
      case FeedInForce::Verdict::Applied:
        events_->raise(d.loop_id(), cstr::msg::SEVERITY_INFO, "disturbance.applied",
                       "C_Af = " + std::to_string(d.c_af()) + " mol/L from " + d.requested_by(), d.c_af(), seq_ + 1);
        break;
      case FeedInForce::Verdict::Unchanged: break;
    }
  }
}

double PlantService::slewLimited(Loop& l, double u) {
  const double limited = SlewLimit{config_.max_slew}.apply(u, l.u_applied);
  if (limited == u) return u;
  ++counters_.slew_limited;
  l.slew_limited_total.Increment();
  if (const auto count = l.refusals.occur("command.slew_limited", Clock::now())) {
    events_->raise(l.id, cstr::msg::SEVERITY_ALARM, "command.slew_limited",
                   "D = " + std::to_string(u) + " 1/min from '" + printableId(l.arbiter.owner()) + "' is more than " +
                       std::to_string(config_.max_slew) + " 1/min from the " + std::to_string(l.u_applied) +
                       " in force; applied " + std::to_string(limited) + " (" + std::to_string(*count) +
                       " clipped since last report)",
                   u, seq_);
  }
  return limited;
}

bool PlantService::allAnswered() const {
  for (const auto& [id, l] : loops_)
    if (!l->arbiter.answered(seq_)) return false;
  return true;
}

PlantService::Commanded PlantService::faultIgnoringEpoch(Loop& l, const ArbiterDecision& d) {
  const auto n = static_cast<uint32_t>(config_.fault_ignore_epoch_periods);
  if (n == 0 || l.last_commander.empty() || d.by == l.last_commander) {
    l.fault_active = false;
    return {d.u, d.by, d.answers_seq};
  }
  if (!l.fault_active) {
    l.fault_active = true;
    l.fault_left = n;
    spdlog::warn("[{}] test fault: '{}' kept applied for {} samples instead of '{}'", l.id, l.last_commander, n, d.by);
  }
  if (l.fault_left == 0) return {d.u, d.by, d.answers_seq};
  --l.fault_left;
  return {l.u_applied, l.last_commander, l.applied_seq};
}

void PlantService::stepLoop(Loop& l) {
  using Kind = ArbiterDecision::Kind;
  const ArbiterDecision d = l.arbiter.decide(seq_);
  double u = l.u_applied;
  switch (d.kind) {
    case Kind::Apply:
    case Kind::Hold: {
      const Commanded c = faultIgnoringEpoch(l, d);
      u = slewLimited(l, c.u);
      if (d.left_failsafe)
        events_->raise(l.id, cstr::msg::SEVERITY_INFO, "failsafe.exit",
                       "commands from '" + c.by + "' again; control resumes", u, seq_);
      // Also when a fail-safe hold lay between the two: the audit trail names every hand-over.
      if (!l.last_commander.empty() && l.last_commander != c.by) {
        ++counters_.handovers;
        events_->raise(l.id, cstr::msg::SEVERITY_INFO, "controller.changed",
                       "'" + c.by + "' replaces '" + l.last_commander + "' at sample " + std::to_string(seq_ + 1) +
                           ", bump " + std::to_string(u - l.u_applied) + " 1/min" +
                           (d.sanctioned ? " (newer epoch)"
                                         : " (owner silent for " + std::to_string(l.arbiter.rules().handover_samples) +
                                               " samples)"),
                       u - l.u_applied, seq_ + 1);
      }
      if (d.kind == Kind::Hold) ++counters_.held_samples;
      l.applied_by = c.by;
      l.last_commander = c.by;
      l.applied_seq = c.answers_seq;
      l.gate.markApplied(d.answers_seq);
      l.mode = cstr::msg::PLANT_NORMAL;
      if (!l.ever_commanded) ++loops_commanded_;
      l.ever_commanded = true;
      break;
    }
    case Kind::Starting:
      l.mode = cstr::msg::PLANT_STARTING;  // hold the steady-state input until a controller answers
      ++counters_.starting_samples;
      break;
    case Kind::FailSafe:
      u = config_.failsafe == FailSafePolicy::Hold ? l.u_applied : config_.safe_input;
      if (d.entered_failsafe)
        events_->raise(l.id, cstr::msg::SEVERITY_ALARM, "failsafe.enter",
                       "no new command for " + std::to_string(l.arbiter.rules().failsafe_samples) +
                           " samples; holding D = " + std::to_string(u) + " 1/min",
                       u, seq_);
      l.mode = cstr::msg::PLANT_FAILSAFE;
      l.applied_by.clear();
      ++counters_.failsafe_samples;
      break;
  }
  l.io->write({u, l.feed.value()});
  // The field-to-field latency: a fresh command answering sample k has now reached the field I/O;
  // the next read is sample seq_ + 1, stamped before the device (or the simulator) is asked.
  if (Clock::duration e2e{}; d.kind == Kind::Apply && l.sensed_to_written.answered(l.applied_seq, Clock::now(), e2e))
    sensor_to_actuator_.record(e2e);
  const auto sensing = Clock::now();
  l.sensed_to_taken.sent(seq_ + 1, sensing);
  l.sensed_to_written.sent(seq_ + 1, sensing);
  l.reading = l.io->read();
  l.feed.measure(l.reading.c_af);
  raiseFieldEvents(l);
  l.u_applied = u;
  l.samples_total.Increment();
  if (l.mode == cstr::msg::PLANT_FAILSAFE) l.failsafe_total.Increment();
  l.mode_gauge.set(static_cast<std::size_t>(l.mode));
}

void PlantService::raiseFieldEvents(Loop& l) {
  static constexpr cstr::msg::Severity kSeverity[] = {cstr::msg::SEVERITY_INFO, cstr::msg::SEVERITY_WARNING,
                                                      cstr::msg::SEVERITY_ALARM, cstr::msg::SEVERITY_CRITICAL};
  for (const FieldEvent& e : l.io->takeEvents())
    events_->raise(l.id, kSeverity[static_cast<int>(e.severity)], e.code, e.text, e.value, seq_);
}

void PlantService::publish(Loop& l) {
  // A bad reading is no measurement: nobody computes a command from it, nor from a device that
  // holds its own safe D (it is not applying ours). Those samples go unanswered, so the arbiter
  // takes the loop to fail-safe after deadline-periods, as for silent controllers.
  if (!l.reading.good() || l.reading.device_failsafe) return;
  auto& m = l.msg;
  const auto x = l.reading.x;
  m.seq(seq_);
  m.model_time(static_cast<double>(seq_) * config_.period);
  m.wall_time_ns(dds::wallNowNs());
  m.c_a(x.ca);
  m.c_b(x.cb);
  m.c_af(l.feed.value());
  m.setpoint(l.setpoint);
  m.u_applied(l.u_applied);
  m.applied_controller(l.applied_by);
  m.applied_command_seq(l.applied_seq);
  m.mode(l.mode);
  l.round_trip.sent(seq_, Clock::now());
  measurement_->write(m);
}

void PlantService::publishAll() {
  // Every other sample in reverse order. Fast DDS 2.9 rescans all instances for the next deadline
  // each time it writes (or receives) the instance that owns its deadline timer, the one written
  // longest ago: in a fixed order that is every write, O(loops^2) per sample (1000 loops did not
  // keep 10 Hz); alternating, the owner comes last, once per sample.
  if (seq_ % 2 == 0) {
    for (auto& [id, l] : loops_) publish(*l);
  } else {
    for (auto it = loops_.rbegin(); it != loops_.rend(); ++it) publish(*it->second);
  }
}

PlantCounters PlantService::run() {
  const auto wall_period =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config_.wallPeriodSeconds()));
  const uint64_t last =
      config_.duration > 0.0 ? static_cast<uint64_t>(std::llround(config_.duration / config_.period)) : UINT64_MAX;
  spdlog::info("plant: {} loop(s), period {} min, {} ({} ms wall per sample)", loops_.size(), config_.period,
               config_.lockstep ? "lock-step" : "scaled real time",
               std::chrono::duration<double, std::milli>(wall_period).count());
  // The plant's declared source: what the measurements come from (docs/field_io.md).
  const std::string source = loops_.begin()->second->io->source();
  spdlog::info("plant: measurements from {}", source);
  events_->raise(loops_.begin()->first, cstr::msg::SEVERITY_INFO, "plant.started",
                 std::to_string(loops_.size()) + " loop(s), " + (config_.lockstep ? "lock-step" : "real time") +
                     ", source " + source);
  for (auto& [id, l] : loops_) raiseFieldEvents(*l);  // the device's connection at the first read
  const auto started = Clock::now();
  auto since_start = [&] { return std::chrono::duration<double>(Clock::now() - started).count(); };
  if (config_.lockstep && config_.lockstep_readers > 0) {
    // A lock-step run is over in a fraction of a second: a reader that matches late misses it.
    const auto give_up = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                            std::chrono::duration<double>(config_.lockstep_timeout));
    while (measurement_->status().matched.load() < config_.lockstep_readers && !tooling::stopRequested() &&
           Clock::now() < give_up)
      wakeup_.waitFor(std::chrono::milliseconds(10));
    if (measurement_->status().matched.load() < config_.lockstep_readers)
      spdlog::warn("plant: {} of {} measurement readers matched after {} s; starting anyway",
                   measurement_->status().matched.load(), config_.lockstep_readers, config_.lockstep_timeout);
  }
  collectInputs();
  for (auto& [id, l] : loops_) publish(*l);
  auto next_tick = Clock::now() + wall_period;
  auto& late_ticks = tooling::telemetry().counter("cstr_plant_late_ticks_total",
                                                  "Ticks whose work ended after the next tick was due (all loops)");
  while (!tooling::stopRequested() && seq_ < last) {
    tooling::telemetry().alive();  // READY=1, watchdog, health file: a stuck loop stops them
    if (config_.lockstep) {
      const auto give_up = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                              std::chrono::duration<double>(config_.lockstep_timeout));
      collectInputs();
      auto republish = Clock::now() + std::chrono::milliseconds(100);
      while (!allAnswered() && !tooling::stopRequested() && Clock::now() < give_up) {
        wakeup_.waitUntil(std::min(give_up, republish));
        collectInputs();
        if (Clock::now() >= republish) {
          // A controller that joined after sample k was published never saw it: say it again.
          for (auto& [id, l] : loops_)
            if (!l->arbiter.answered(seq_)) publish(*l);
          republish = Clock::now() + std::chrono::milliseconds(100);
        }
      }
    } else {
      while (!tooling::stopRequested() && Clock::now() < next_tick) {
        wakeup_.waitUntil(next_tick);
        collectInputs();
      }
      next_tick += wall_period;
      // Late by more than a period (the host stalled): start a new grid instead of catching up
      // in a burst. A burst would publish samples faster than anyone can answer them, and the
      // arbiter, counting samples, would take that for silent controllers. Model time pauses
      // with the host, as a simulated reactor should.
      if (Clock::now() > next_tick) next_tick = Clock::now() + wall_period;
      collectInputs();  // what arrived while this thread was late
    }
    if (tooling::stopRequested()) break;
    for (auto& [id, l] : loops_) stepLoop(*l);
    ++seq_;
    ++counters_.samples;
    publishAll();
    // Start-up and overload figures for docs/performance.md ("Scale").
    if (counters_.first_match_s < 0.0 && commands_->status().matched.load() > 0)
      counters_.first_match_s = since_start();
    if (counters_.all_commanded_s < 0.0 && loops_commanded_ == loops_.size()) counters_.all_commanded_s = since_start();
    if (!config_.lockstep && Clock::now() > next_tick) {
      ++counters_.late_ticks;
      late_ticks.Increment();
    }
  }
  counters_.command_deadline_missed = commands_->status().deadline_missed.load();
  events_->raise(loops_.begin()->first, cstr::msg::SEVERITY_INFO, "plant.stopped",
                 "after " + std::to_string(counters_.samples) + " samples");
  spdlog::info(
      "plant: stopped after {} samples ({} in fail-safe, {} held, {} hand-overs, {} commands refused, {} "
      "late ticks)",
      counters_.samples, counters_.failsafe_samples, counters_.held_samples, counters_.handovers, counters_.refused,
      counters_.late_ticks);
  // Both, whatever the first returns: || would skip the events when the measurements time out.
  const bool measurements_acked = measurement_->flush(dds::kShutdownFlush);
  const bool events_acked = events_->flush(dds::kShutdownFlush);
  if (!measurements_acked || !events_acked)
    spdlog::warn("plant: a reader did not acknowledge the last samples within {} ms", dds::kShutdownFlush.count());
  return counters_;
}

void PlantService::writeStats(const std::string& file, const PlantCounters& counters) const {
  std::ofstream f(file);
  f << nlohmann::json{{"loops", config_.loops.size()},
                      {"samples", counters.samples},
                      {"failsafe_samples", counters.failsafe_samples},
                      {"held_samples", counters.held_samples},
                      {"handovers", counters.handovers},
                      {"starting_samples", counters.starting_samples},
                      {"refused", counters.refused},
                      {"not_entitled", counters.not_entitled},
                      {"slew_limited", counters.slew_limited},
                      {"late_ticks", counters.late_ticks},
                      {"command_deadline_missed", counters.command_deadline_missed},
                      {"first_match_s", counters.first_match_s},
                      {"all_commanded_s", counters.all_commanded_s},
                      {"latency_recorded", latency_.size()},
                      {"latency_dropped", latency_.dropped()}}
           .dump(2)
    << '\n';
  if (!f) throw std::runtime_error("cannot write stats file '" + file + "'");
}

}  // namespace cstr::plant
