// Requests from cstrctl and cstr-hmi: validate, check against the loop's state, publish, and answer either at
// once (queries, refusals) or when the plant or the controller shows the effect (Pending).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "cstr/dds/requests.hpp"
#include "supervisor_service.hpp"
#include "cstr/feed_range.hpp"

namespace cstr::supervisor {

using cstr::msg::Severity;
using Kind = PendingRequest::Kind;

namespace {
constexpr std::size_t kMaxDeferred = 256;
long long elapsedMs(Clock::time_point from, Clock::time_point to) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(to - from).count();
}
/// "request 17 by alice via cstr-hmi (CN=cstr-hmi, authenticated)": every event about a request names it so.
std::string who(const cstr::msg::Request& r, const CheckedIdentity& id) {
  return "request " + std::to_string(r.request_id()) + " by " + id.text();
}
/// The reachable C_B interval for messages, rounded inwards so every value shown is accepted.
std::string rangeText(const ReachableSet& r) {
  return "[" + significant(std::ceil(r.cb_lo * 1e4) / 1e4) + ", " + significant(std::floor(r.cb_hi * 1e4) / 1e4) + "]";
}
std::string signedFmt(double v) { return (v >= 0.0 ? "+" : "") + significant(v, 4); }

cstr::msg::Reply toReply(const RequestAnswer& a) {
  cstr::msg::Reply y;
  y.loop_id(a.loop);
  y.client_id(a.client);
  y.request_id(a.request_id);
  y.ok(a.code == msg::REPLY_OK);
  y.code(static_cast<msg::ReplyCode>(a.code));
  y.message(a.message);
  y.body_json(a.body_json);
  return y;
}
}  // namespace

PendingRequest SupervisorService::pendingFor(PendingRequest::Kind kind, const Asked& a, const ParsedRequest& p,
                                             Clock::time_point now) {
  PendingRequest q;
  q.kind = kind;
  q.loop = a.r.loop_id();
  q.client = a.r.client_id();
  q.by = a.who.text();
  q.request_id = a.r.request_id();
  q.started = now;
  q.deadline = now + p.timeout;
  return q;
}

void SupervisorService::onRequest(const cstr::msg::Request& r, const dds::SampleMeta& meta, Clock::time_point now) {
  LoopState* l = loop(r.loop_id());
  if (l == nullptr) return;  // another supervisor may host that loop
  // Who wrote it, as discovery and the certificate know it, before anything the request says is
  // believed: a forged repeat of a genuine request must not be answered from the cache either.
  const dds::WriterIdentity writer = participant_->writers().lookup(meta.writer);
  Asked a{r, identity_check_.check({r.requester().user(), r.requester().tool()},
                                   {dds::WriterDirectory::text(meta.writer), writer.subject})};
  switch (a.who.verdict) {
    case IdentityVerdict::Accepted: break;
    case IdentityVerdict::Unresolved:
      // The client repeats every second; by then discovery has reported the certificate.
      spdlog::debug("[{}] request {} not answered yet: {}", l->id, r.request_id(), a.who.reason);
      return;
    case IdentityVerdict::Malformed:
      events_->raise(
          l->id, Severity::SEVERITY_WARNING, "request.bad",
          a.who.reason + " (request " + std::to_string(r.request_id()) + " from " + printable(r.client_id()) + ")");
      reply(l->id, r.client_id(), r.request_id(), msg::REPLY_BAD_REQUEST, a.who.reason);
      return;
    case IdentityVerdict::Forged: {
      const std::string text = a.who.reason + " (" + requests::kindText(r.args()._d()) + " request " +
                               std::to_string(r.request_id()) + " from " + printable(r.client_id()) + ")";
      if (const auto change = l->sup.forgedRequest(text, steadySeconds(now))) announce(*l, *change);
      // One event per certificate and second, with the count: a forger writing in a loop must not
      // flood the record (the alarm counts every attempt).
      if (const auto n = forged_events_.occur(a.who.certificate.value_or(""), now))
        events_->raise(l->id, Severity::SEVERITY_ALARM, "request.refused.forged",
                       text + (*n > 1 ? " (" + std::to_string(*n) + " since the last report)" : ""));
      reply(l->id, r.client_id(), r.request_id(), msg::REPLY_REFUSED,
            "refused: " + a.who.reason + "; the tool must be the CN of the requester's certificate");
      return;
    }
  }
  onChecked(a, now);
}

void SupervisorService::onChecked(const Asked& a, Clock::time_point now) {
  const cstr::msg::Request& r = a.r;
  LoopState* l = loop(r.loop_id());
  if (l == nullptr) return;
  switch (book_.seen(l->id, r.client_id(), r.request_id())) {
    case RequestBook::Seen::Answered: {
      // A repeat of a request already answered (the first reply may have raced discovery).
      auto again = toReply(*book_.answerTo(r.client_id(), r.request_id()));
      reply_out_->write(again);
      return;
    }
    case RequestBook::Seen::InProgress: return;
    case RequestBook::Seen::New: break;
  }
  if (!l->sup.decided()) {
    const bool queued = std::any_of(deferred_.begin(), deferred_.end(), [&](const auto& d) {
      return d.r.client_id() == r.client_id() && d.r.request_id() == r.request_id();
    });
    if (!queued && deferred_.size() < kMaxDeferred) deferred_.push_back(a);
    return;
  }
  ParsedRequest parsed;
  try {
    parsed = validateRequest(r);
  } catch (const BadRequest& e) {
    events_->raise(l->id, Severity::SEVERITY_WARNING, "request.bad",
                   std::string(e.what()) + " (" + who(r, a.who) + ")");
    reply(l->id, r.client_id(), r.request_id(), msg::REPLY_BAD_REQUEST, e.what());
    return;
  }
  try {
    handle(*l, a, parsed, now);
  } catch (const std::exception& e) {
    // Never let one request take the supervisor down; say what went wrong instead.
    events_->raise(l->id, Severity::SEVERITY_ALARM, "request.failed",
                   requests::kindText(r.args()._d()) + " failed: " + e.what() + " (" + who(r, a.who) + ")");
    reply(l->id, r.client_id(), r.request_id(), msg::REPLY_BAD_REQUEST,
          requests::kindText(r.args()._d()) + " failed: " + e.what());
  }
}

void SupervisorService::handle(LoopState& l, const Asked& a, const ParsedRequest& p, Clock::time_point now) {
  const cstr::msg::Request& r = a.r;
  if (std::holds_alternative<StatusCmd>(p.command)) {
    std::string summary = "loop " + l.id + ": active '" + l.sup.active() + "' epoch " + std::to_string(l.sup.epoch());
    if (l.measurement)
      summary += ", plant " + std::string(dds::wire::name(l.measurement->mode())) + " at sample " +
                 std::to_string(l.measurement->seq());
    const auto active = std::count_if(l.sup.alarms().standing().begin(), l.sup.alarms().standing().end(),
                                      [](const Alarm& x) { return x.active; });
    summary += ", " + std::to_string(active) + " active alarm(s), " +
               std::to_string(l.sup.alarms().standing().size() - static_cast<std::size_t>(active)) +
               " cleared awaiting acknowledgement";
    reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK, summary, statusJson(l, now));
  } else if (std::holds_alternative<ControllersCmd>(p.command)) {
    reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK,
          std::to_string(l.controllers.size()) + " controller(s) on loop " + l.id,
          {{"loop", l.id},
           {"active", {{"id", l.sup.active()}, {"epoch", l.sup.epoch()}}},
           {"controllers", controllersJson(l, now)}});
  } else if (std::holds_alternative<AlarmsCmd>(p.command)) {
    reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK,
          std::to_string(l.sup.alarms().standing().size()) + " standing alarm(s) on loop " + l.id,
          {{"loop", l.id}, {"alarms", alarmsJson(l, false, now)}});
  } else if (const auto* ack = std::get_if<AckCmd>(&p.command)) {
    const std::string by = a.who.text();
    const auto change = l.sup.acknowledge(ack->alarm, by, steadySeconds(now));
    if (!change) {
      std::string standing;
      for (const auto& s : l.sup.alarms().standing())
        standing += (standing.empty() ? "" : ", ") + std::to_string(s.id) + " " + s.code + " (" + s.state() + ")";
      return refuse(l, a, "ack.refused",
                    "no standing alarm '" + ack->alarm + "' on loop " + l.id +
                        "; standing: " + (standing.empty() ? "none" : standing));
    }
    announce(l, *change, by);
    reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK,
          "alarm " + std::to_string(change->alarm.id) + " " + change->alarm.code + " acknowledged by " + by +
              (change->alarm.active ? "; the condition still holds" : "; cleared, removed"),
          {{"loop", l.id}, {"alarm", alarmJson(change->alarm, now)}});
  } else if (const auto* e = std::get_if<EventsCmd>(&p.command)) {
    auto body = eventsJson(l, e->last, e->min_severity, e->code_prefix);
    const auto n = body["events"].size();
    reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK,
          std::to_string(n) + " of " + std::to_string(l.events.size()) + " event(s) on loop " + l.id, body);
  } else if (const auto* s = std::get_if<SwapCmd>(&p.command)) {
    handleSwap(l, a, *s, p, now);
  } else if (const auto* sp = std::get_if<SetpointCmd>(&p.command)) {
    handleSetpoint(l, a, *sp, p, now);
  } else if (const auto* d = std::get_if<DisturbCmd>(&p.command)) {
    handleDisturb(l, a, *d, p, now);
  } else if (const auto* t = std::get_if<TuneCmd>(&p.command)) {
    handleTune(l, a, *t, p, now);
  } else if (const auto* n = std::get_if<NoticeCmd>(&p.command)) {
    // Only a tool that logs its users in reports notices (cstr-hmi's login throttle); recorded
    // under its checked identity.
    if (std::find(std::begin(kVouchingTools), std::end(kVouchingTools), a.who.tool) == std::end(kVouchingTools))
      return refuse(l, a, "request.refused", "notice '" + n->code + "' comes only from cstr-hmi");
    events_->raise(l.id, Severity::SEVERITY_WARNING, n->code, n->text + " (reported by " + who(r, a.who) + ")");
    reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK, "notice recorded");
  }
}

void SupervisorService::handleSwap(LoopState& l, const Asked& a, const SwapCmd& c, const ParsedRequest& p,
                                   Clock::time_point now) {
  const cstr::msg::Request& r = a.r;
  if (const PendingRequest* q = book_.swapInProgress(l.id))
    return refuse(l, a, "swap.refused",
                  "a swap to '" + q->controller + "' (request " + std::to_string(q->request_id) +
                      ") is still in progress on loop " + l.id + "; try again when it completes");
  const auto* target = l.controller(c.controller);
  if (target == nullptr)
    return refuse(l, a, "swap.refused",
                  "controller '" + c.controller + "' is unknown on loop " + l.id + "; known: " + l.knownControllers());
  if (!l.alive(c.controller))
    return refuse(l, a, "swap.refused",
                  "controller '" + c.controller + "' is lost (last status " +
                      std::to_string(elapsedMs(target->last_seen, now)) + " ms ago); known: " + l.knownControllers());
  if (target->status.role() == cstr::msg::ROLE_FAULT)
    return refuse(l, a, "swap.refused",
                  "controller '" + c.controller + "' reports a fault; known: " + l.knownControllers());
  if (c.controller == l.sup.active()) {
    // Nothing to do is not an error: the loop is where the operator wants it (exit 0, no epoch).
    const std::string text = "controller '" + c.controller + "' is already in charge (epoch " +
                             std::to_string(l.sup.epoch()) + "); nothing to swap";
    events_->raise(l.id, Severity::SEVERITY_INFO, "swap.noop", text + " (" + who(r, a.who) + ")", l.sup.epoch(),
                   l.measurement ? l.measurement->seq() : 0);
    return reply(l.id, r.client_id(), r.request_id(), msg::REPLY_OK, text,
                 {{"controller", c.controller}, {"epoch", l.sup.epoch()}, {"noop", true}});
  }

  const std::string from = l.sup.active();
  const auto decision = l.sup.swapTo(c.controller, a.who.text());
  const uint32_t epoch = decision.epoch;
  publishActive(l, decision);
  events_->raise(
      l.id, Severity::SEVERITY_INFO, "swap.requested",
      "swap from '" + from + "' to '" + c.controller + "' (epoch " + std::to_string(epoch) + ", " + who(r, a.who) + ")",
      epoch, l.measurement ? l.measurement->seq() : 0);
  PendingRequest q = pendingFor(Kind::Swap, a, p, now);
  q.controller = c.controller;
  q.epoch = epoch;
  q.u_before = l.measurement ? l.measurement->u_applied() : 0.0;
  book_.add(std::move(q));
}

void SupervisorService::handleSetpoint(LoopState& l, const Asked& a, const SetpointCmd& c, const ParsedRequest& p,
                                       Clock::time_point now) {
  const cstr::msg::Request& r = a.r;
  // The reachable set depends on the feed in force: a disturbed plant reaches less.
  const double caf = l.measurement ? l.measurement->c_af() : config_.model.caf_s;
  const ReachableSet rs = l.sup.reachable(caf);
  if (!rs.contains(c.value))
    return refuse(l, a, "setpoint.refused",
                  "setpoint C_B = " + significant(c.value) + " mol/L is unreachable at C_Af = " + significant(caf) +
                      " mol/L left of the yield peak (D <= " + significant(rs.d_at_max, 4) +
                      " 1/min); allowed: " + rangeText(rs) + " mol/L");
  supersede(l.id, Kind::Setpoint, a, "");
  const std::string was = l.setpoint ? significant(*l.setpoint) : "unknown";
  publishSetpoint(l, c.value, a.who.text(), r.request_id());
  events_->raise(l.id, Severity::SEVERITY_INFO, "setpoint.requested",
                 "setpoint C_B = " + significant(c.value) + " mol/L (was " + was + ", " + who(r, a.who) + ")", c.value,
                 l.measurement ? l.measurement->seq() : 0);
  PendingRequest q = pendingFor(Kind::Setpoint, a, p, now);
  q.value = c.value;
  book_.add(std::move(q));
}

void SupervisorService::handleDisturb(LoopState& l, const Asked& a, const DisturbCmd& c, const ParsedRequest& p,
                                      Clock::time_point now) {
  const cstr::msg::Request& r = a.r;
  if (!feedConcentrationAllowed(c.caf))
    return refuse(
        l, a, "disturbance.refused",
        "disturbance C_Af = " + significant(c.caf) + " mol/L is out of range; allowed: " + feedConcentrationRange());
  supersede(l.id, Kind::Disturbance, a, "");
  cstr::msg::Disturbance d;
  d.loop_id(l.id);
  d.c_af(c.caf);
  d.requested_by(a.who.text());
  d.request_id(r.request_id());
  disturbance_out_->write(d);
  std::string note;
  if (l.setpoint && c.caf > 0.0) {
    // The loop will hold the most it can, and the setpoint.unreachable alarm stands meanwhile.
    const ReachableSet rs = l.sup.reachable(c.caf);
    if (!rs.contains(*l.setpoint))
      note = "; the setpoint " + significant(*l.setpoint) + " mol/L becomes unreachable (allowed " + rangeText(rs) +
             "): the loop will hold " + significant(rs.cb_hi, 5) + " mol/L";
  }
  events_->raise(l.id, Severity::SEVERITY_INFO, "disturbance.requested",
                 "C_Af = " + significant(c.caf) + " mol/L (" + who(r, a.who) + ")" + note, c.caf,
                 l.measurement ? l.measurement->seq() : 0);
  PendingRequest q = pendingFor(Kind::Disturbance, a, p, now);
  q.value = c.caf;
  book_.add(std::move(q));
}

void SupervisorService::handleTune(LoopState& l, const Asked& a, const TuneCmd& c, const ParsedRequest& p,
                                   Clock::time_point now) {
  const cstr::msg::Request& r = a.r;
  const auto* target = l.controller(c.controller);
  if (target == nullptr)
    return refuse(l, a, "tune.refused",
                  "controller '" + c.controller + "' is unknown on loop " + l.id + "; known: " + l.knownControllers());
  if (!l.alive(c.controller))
    return refuse(l, a, "tune.refused", "controller '" + c.controller + "' is lost; known: " + l.knownControllers());
  // The controller checks its own ranges; the loop's actuator range is the supervisor's to know:
  // a controller limit outside it would be clipped by the plant (or refused) without a word.
  for (const auto& v : c.parameters) {
    if (!v.text.empty()) continue;
    if (v.name == "u_max" && !(v.value > 0.0 && v.value <= config_.u_max))
      return refuse(l, a, "tune.refused",
                    "u_max = " + significant(v.value) + " 1/min is outside the loop's input range; allowed: (0, " +
                        significant(config_.u_max) + "] 1/min (the plant's limit, supervisor --u-max)");
    if (v.name == "u_min" && !(v.value >= 0.0 && v.value < config_.u_max))
      return refuse(l, a, "tune.refused",
                    "u_min = " + significant(v.value) + " 1/min is outside the loop's input range; allowed: [0, " +
                        significant(config_.u_max) + ") 1/min");
  }
  supersede(l.id, Kind::Tune, a, c.controller);
  cstr::msg::Tuning t;
  t.loop_id(l.id);
  t.controller_id(c.controller);
  t.request_id(nextTuneId());
  t.force(c.force);
  std::string list;
  for (const auto& v : c.parameters) {
    cstr::msg::Parameter param;
    param.name(v.name);
    param.value(v.value);
    param.text(v.text);
    t.parameters().push_back(param);
    list += (list.empty() ? "" : " ") + v.name + "=" + (v.text.empty() ? significant(v.value, 10) : v.text);
  }
  tuning_out_->write(t);
  events_->raise(l.id, Severity::SEVERITY_INFO, "tune.forwarded",
                 list + (c.force ? " (--force: past the stability bounds)" : "") + " forwarded to '" + c.controller +
                     "' as tuning request " + std::to_string(t.request_id()) + " (" + who(r, a.who) + ")",
                 0.0, l.measurement ? l.measurement->seq() : 0);
  PendingRequest q = pendingFor(Kind::Tune, a, p, now);
  q.controller = c.controller;
  q.tune_id = t.request_id();
  for (const auto& param : target->status.parameters()) q.parameters_before.emplace_back(param.name(), param.value());
  book_.add(std::move(q));
}

void SupervisorService::completeOnMeasurement(LoopState& l, Clock::time_point now) {
  const auto& m = *l.measurement;
  for (const PendingRequest& q : book_.completedBy(l.id, PlantShows{m.applied_controller(), m.setpoint(), m.c_af()})) {
    const auto ms = elapsedMs(q.started, now);
    switch (q.kind) {
      case Kind::Swap: {
        // The first sample whose input came from the new controller: the bump is its step.
        const double before = l.has_prev ? l.prev_u_applied : q.u_before;
        const double bump = m.u_applied() - before;
        const std::string text = "swap to " + q.controller + " applied at sample " + std::to_string(m.seq()) +
                                 ", bump " + signedFmt(bump) + " 1/min, " + std::to_string(ms) + " ms";
        events_->raise(l.id, Severity::SEVERITY_INFO, "swap.applied",
                       text + " (epoch " + std::to_string(q.epoch) + ", request " + std::to_string(q.request_id) +
                           " by " + q.by + ")",
                       bump, m.seq(), m.model_time());
        reply(l.id, q.client, q.request_id, msg::REPLY_OK, text,
              {{"controller", q.controller},
               {"epoch", q.epoch},
               {"sample", m.seq()},
               {"model_time", m.model_time()},
               {"bump", bump},
               {"u_before", before},
               {"u_after", m.u_applied()},
               {"elapsed_ms", ms}});
        break;
      }
      case Kind::Setpoint:
        reply(l.id, q.client, q.request_id, msg::REPLY_OK,
              "setpoint C_B = " + significant(q.value) + " mol/L in force at sample " + std::to_string(m.seq()) + ", " +
                  std::to_string(ms) + " ms",
              {{"setpoint", q.value}, {"sample", m.seq()}, {"c_b", m.c_b()}, {"elapsed_ms", ms}});
        break;
      case Kind::Disturbance:
        reply(l.id, q.client, q.request_id, msg::REPLY_OK,
              "C_Af = " + significant(q.value) + " mol/L in force at sample " + std::to_string(m.seq()) + ", " +
                  std::to_string(ms) + " ms",
              {{"c_af", q.value}, {"sample", m.seq()}, {"elapsed_ms", ms}});
        break;
      case Kind::Tune: break;  // a status answers a tuning, never a sample
    }
  }
}

void SupervisorService::refuseOnPlantEvent(const LoopState& l, const cstr::msg::Event& e) {
  // The plant's own word ends the request, rather than its timeout: a device that measures the feed
  // (docs/field_io.md) refuses every C_Af, and only the plant knows its device.
  for (const PendingRequest& q : book_.feedRefused(l.id, e.value()))
    reply(q.loop, q.client, q.request_id, msg::REPLY_REFUSED,
          "C_Af = " + significant(q.value) + " mol/L refused by " + e.source() + ": " + e.text(), {{"c_af", q.value}});
}

void SupervisorService::completeOnStatus(Clock::time_point now) {
  if (book_.pendingCount() == 0) return;
  for (const auto& [loop_id, l] : loops_)
    for (const auto& [controller_id, c] : l.controllers)
      for (const PendingRequest& q : book_.tuningAnswered(loop_id, controller_id, c.status.last_request_id()))
        answerTuning(q, c, now);
}

void SupervisorService::answerTuning(const PendingRequest& q, const ControllerView& c, Clock::time_point now) {
  const bool ok = c.status.last_request_ok();
  std::string text = "'" + q.controller + "' " + (ok ? "applied the tuning: " : "refused the tuning: ") +
                     c.status.last_request_message();
  // Old and new value of every parameter the tuning changed, as the controller reports them.
  nlohmann::json params = nlohmann::json::object();
  nlohmann::json changed = nlohmann::json::object();
  std::string changes;
  for (const auto& p : c.status.parameters()) {
    params[p.name()] = p.value();
    for (const auto& [name, old] : q.parameters_before)
      if (name == p.name() && old != p.value()) {
        changed[name] = {{"old", old}, {"new", p.value()}};
        changes +=
            (changes.empty() ? "" : ", ") + name + " " + significant(old, 10) + " -> " + significant(p.value(), 10);
      }
  }
  if (ok && !changes.empty()) text += " (" + changes + ")";
  events_->raise(q.loop, ok ? Severity::SEVERITY_INFO : Severity::SEVERITY_WARNING, "tune.result",
                 text + " (tuning request " + std::to_string(q.tune_id) + ", request " + std::to_string(q.request_id) +
                     " by " + q.by + ")");
  reply(q.loop, q.client, q.request_id, ok ? msg::REPLY_OK : msg::REPLY_REFUSED, text,
        {{"controller", q.controller},
         {"ok", ok},
         {"message", c.status.last_request_message()},
         {"parameters", params},
         {"changed", changed},
         {"elapsed_ms", elapsedMs(q.started, now)}});
}

void SupervisorService::expirePending(Clock::time_point now) {
  for (const PendingRequest& q : book_.expired(now)) {
    const LoopState* l = loop(q.loop);
    const auto* m = l && l->measurement ? &*l->measurement : nullptr;
    const std::string within = " within " + std::to_string(elapsedMs(q.started, q.deadline)) + " ms";
    std::string text;
    switch (q.kind) {
      case Kind::Swap:
        text = "swap to '" + q.controller + "' (epoch " + std::to_string(q.epoch) + ") not applied" + within +
               (m ? "; the plant applies '" + m->applied_controller() + "'" : "; no measurement from the plant");
        break;
      case Kind::Setpoint:
        text = "setpoint " + significant(q.value) + " mol/L not confirmed by the plant" + within +
               (m ? "; it reports " + significant(m->setpoint()) : "; no measurement from the plant");
        break;
      case Kind::Disturbance:
        text = "C_Af = " + significant(q.value) + " mol/L not confirmed by the plant" + within +
               (m ? "; it reports " + significant(m->c_af()) : "; no measurement from the plant");
        break;
      case Kind::Tune:
        text = "controller '" + q.controller + "' did not answer tuning request " + std::to_string(q.tune_id) + within;
        break;
    }
    events_->raise(q.loop, Severity::SEVERITY_WARNING, "request.timeout",
                   text + " (request " + std::to_string(q.request_id) + " by " + q.by + ")");
    reply(q.loop, q.client, q.request_id, msg::REPLY_TIMEOUT, text);
  }
}

void SupervisorService::supersede(const std::string& loop_id, PendingRequest::Kind kind, const Asked& by,
                                  const std::string& controller) {
  for (const PendingRequest& q : book_.supersede(loop_id, kind, controller))
    reply(q.loop, q.client, q.request_id, msg::REPLY_REFUSED, "superseded by " + who(by.r, by.who));
}

void SupervisorService::refuse(LoopState& l, const Asked& a, const std::string& event_code,
                               const std::string& message) {
  events_->raise(l.id, Severity::SEVERITY_WARNING, event_code, message + " (" + who(a.r, a.who) + ")");
  reply(l.id, a.r.client_id(), a.r.request_id(), msg::REPLY_REFUSED, message);
}

void SupervisorService::reply(const std::string& loop_id, const std::string& client, uint64_t request_id,
                              msg::ReplyCode code, const std::string& message, const nlohmann::json& body) {
  RequestAnswer answer{loop_id, client, request_id, static_cast<int>(code), message, dumpJson(body)};
  auto y = toReply(answer);
  if (!reply_out_->write(y))
    spdlog::warn("[{}] reply to {} request {} could not be written", loop_id, client, request_id);
  book_.answered(std::move(answer));
}

uint64_t SupervisorService::nextTuneId() {
  // Microseconds of wall time: unique and increasing across supervisor restarts, so a controller
  // never mistakes a new request for one it answered before.
  const auto us = static_cast<uint64_t>(dds::wallNowNs() / 1000);
  last_tune_id_ = std::max(last_tune_id_ + 1, us);
  return last_tune_id_;
}

}  // namespace cstr::supervisor
