#include "loop_state.hpp"

#include <algorithm>
#include <cmath>

#include "cstr/dds/forecast_json.hpp"
#include "request.hpp"

namespace cstr::supervisor {

ControlRole toCore(cstr::msg::ControllerRole r) {
  // A value we do not know is neither active nor a fault.
  return dds::wire::toCore(r).value_or(ControlRole::Standby);
}

PlantMode toCore(cstr::msg::PlantMode m) { return dds::wire::toCore(m).value_or(PlantMode::Starting); }

nlohmann::json plantJson(const LoopState& l) {
  if (!l.measurement) return nullptr;
  const auto& m = *l.measurement;
  return {{"seq", m.seq()},
          {"model_time", m.model_time()},
          {"wall_time_ns", m.wall_time_ns()},
          {"c_a", m.c_a()},
          {"c_b", m.c_b()},
          {"c_af", m.c_af()},
          {"setpoint", m.setpoint()},
          {"u_applied", m.u_applied()},
          {"applied_controller", m.applied_controller()},
          {"applied_since", l.sup.appliedSince()},
          {"mode", dds::wire::name(m.mode())},
          {"peak", peakJson(l)}};
}

nlohmann::json peakJson(const LoopState& l) {
  const auto& p = l.sup.peak();
  if (!p) return nullptr;
  // The setpoint requested and the one the loop holds, by the controllers' own rule (PeakGuard).
  return {{"setpoint_requested", p->requested},
          {"setpoint_in_force", p->setpoint},
          {"clamped", p->clamped()},
          {"reachable_max", p->cb_limit},
          {"d_limit", p->u_limit},
          {"d_peak", p->d_peak},
          {"cb_peak", p->cb_peak},
          {"branch", toString(p->branch)}};
}

nlohmann::json controllersJson(const LoopState& l, Clock::time_point now) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& [id, c] : l.controllers) {
    nlohmann::json params = nlohmann::json::object();
    for (const auto& p : c.status.parameters()) params[p.name()] = p.value();
    const auto age = std::chrono::duration_cast<std::chrono::milliseconds>(now - c.last_seen).count();
    list.push_back({{"id", id},
                    {"algorithm", c.status.algorithm()},
                    // A dead controller's last status still says what it was; the row must not.
                    {"role", l.alive(id) ? dds::wire::name(c.status.role()) : "lost"},
                    {"last_role", dds::wire::name(c.status.role())},
                    {"alive", l.alive(id)},
                    {"strength", c.status.strength()},
                    {"epoch", c.status.epoch()},
                    {"last_u", c.status.last_u()},
                    {"last_answered_seq", c.status.last_answered_seq()},
                    {"commands_sent", c.status.commands_sent()},
                    {"period_min", c.status.period()},  // its session's timing, as it declares it
                    {"deadline_periods", c.status.deadline_periods()},
                    // null: it regulates to the setpoint in force (Controller::economicTarget)
                    {"target_c_b", std::isfinite(c.status.target_c_b()) ? nlohmann::json(c.status.target_c_b())
                                                                        : nlohmann::json(nullptr)},
                    {"last_status_ms", age},
                    {"forecast", dds::forecastJson<nlohmann::json>(c.status)},  // the HMI draws the one in charge
                    {"parameters", params}});
  }
  return list;
}

nlohmann::json alarmJson(const Alarm& a, Clock::time_point now) {
  const double now_s = steadySeconds(now);
  const auto wall = [&](double t) { return dds::wallNowNs() - static_cast<int64_t>((now_s - t) * 1e9); };
  return {{"id", a.id},
          {"code", a.code},
          {"severity", dds::wire::name(static_cast<cstr::msg::Severity>(a.severity))},
          {"state", a.state()},
          {"count", a.count},
          {"text", a.text},
          {"since_wall_ns", wall(a.raised_s)},
          {"changed_wall_ns", wall(a.last_change_s)},
          {"sample", a.sample},
          {"acknowledged_by", a.acknowledged ? nlohmann::json(a.acknowledged_by) : nlohmann::json(nullptr)}};
}

nlohmann::json alarmsJson(const LoopState& l, bool active_only, Clock::time_point now) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& a : l.sup.alarms().standing())
    if (!active_only || a.active) list.push_back(alarmJson(a, now));
  return list;
}

nlohmann::json statusJson(const LoopState& l, Clock::time_point now) {
  return {{"loop", l.id},
          {"plant", plantJson(l)},
          {"setpoint", l.setpoint ? nlohmann::json(*l.setpoint) : nlohmann::json(nullptr)},
          {"active", {{"id", l.sup.active()}, {"epoch", l.sup.epoch()}}},
          {"controllers", controllersJson(l, now)},
          {"alarms", alarmsJson(l, true, now)},
          {"unacknowledged", std::count_if(l.sup.alarms().standing().begin(), l.sup.alarms().standing().end(),
                                           [](const Alarm& a) { return !a.acknowledged; })}};
}

nlohmann::json eventsJson(const LoopState& l, std::size_t last, int min_severity, const std::string& code_prefix) {
  // Replayed (transient-local) events arrive grouped by source after a restart: order by time.
  std::vector<const cstr::msg::Event*> sorted;
  sorted.reserve(l.events.size());
  for (const auto& e : l.events)
    if (static_cast<int>(e.severity()) >= min_severity && e.code().rfind(code_prefix, 0) == 0) sorted.push_back(&e);
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const auto* a, const auto* b) { return a->wall_time_ns() < b->wall_time_ns(); });
  const std::size_t from = sorted.size() > last ? sorted.size() - last : 0;
  nlohmann::json list = nlohmann::json::array();
  for (std::size_t i = from; i < sorted.size(); ++i) {
    const auto& e = *sorted[i];
    list.push_back({{"source", e.source()},
                    {"seq", e.seq()},
                    {"wall_time_ns", e.wall_time_ns()},
                    // Not tied to a sample (-1 and 0 on the wire): absent, so null in JSON.
                    {"model_time", e.model_time() < 0.0 ? nlohmann::json() : nlohmann::json(e.model_time())},
                    {"sample", e.sample() == 0 ? nlohmann::json() : nlohmann::json(e.sample())},
                    {"severity", dds::wire::name(e.severity())},
                    {"code", e.code()},
                    {"text", e.text()},
                    {"value", e.value()}});
  }
  return {{"loop", l.id}, {"total", l.events.size()}, {"matching", sorted.size()}, {"events", list}};
}

std::string dumpJson(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace cstr::supervisor
