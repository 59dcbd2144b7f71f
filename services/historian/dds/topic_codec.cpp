#include "dds/topic_codec.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "cstr/controller.hpp"  // kMaxForecastPoints
#include "cstr/dds/forecast_json.hpp"
#include "cstr/dds/requests.hpp"

#include <cmath>
#include <optional>

#include "cstr/dds/wire_names.hpp"
#include "store/session_timing.hpp"

namespace cstr::historian {

using nlohmann::ordered_json;

namespace {
// What the record does not name is read as the state a row of that kind starts in.
cstr::msg::PlantMode parseMode(std::string_view s) {
  return dds::wire::parseMode(s).value_or(cstr::msg::PLANT_STARTING);
}
cstr::msg::ControllerRole parseRole(std::string_view s) {
  return dds::wire::parseRole(s).value_or(cstr::msg::ROLE_STANDBY);
}
cstr::msg::Severity parseSeverity(std::string_view s) {
  return dds::wire::parseSeverity(s).value_or(cstr::msg::SEVERITY_INFO);
}
// Parameters as an ordered JSON object; doubles are printed shortest-round-trip, so decoding
// gives back the same bits.
ordered_json parametersObject(const std::vector<cstr::msg::Parameter>& ps) {
  ordered_json j = ordered_json::object();
  for (const auto& p : ps) {
    if (p.text().empty()) j[p.name()] = p.value();
    else j[p.name()] = p.text();  // a named choice: recorded as the word the operator sent
  }
  return j;
}
std::string parametersJson(const std::vector<cstr::msg::Parameter>& ps) { return parametersObject(ps).dump(); }
std::vector<cstr::msg::Parameter> parseParameters(const ordered_json& j) {
  std::vector<cstr::msg::Parameter> out;
  if (!j.is_object()) return out;
  for (const auto& [k, v] : j.items()) {
    cstr::msg::Parameter p;
    p.name(k);
    if (v.is_string()) p.text(v.get<std::string>());
    p.value(v.is_number() ? v.get<double>() : std::nan(""));
    out.push_back(p);
  }
  return out;
}
// A status's economic target is recorded beside its parameters (schema.hpp, kTargetKey), older
// rows and NaN (none) without it.
std::vector<cstr::msg::Parameter> statusParameters(const cstr::msg::ControllerStatus& m) {
  auto ps = m.parameters();
  if (std::isfinite(m.target_c_b())) ps.push_back(requests::parameter(std::string(kTargetKey), m.target_c_b()));
  return ps;
}
// ... and so is its forecast (kForecastKey), as an object: the numbers round-trip exactly.
std::string statusParametersJson(const cstr::msg::ControllerStatus& m) {
  ordered_json j = parametersObject(statusParameters(m));
  if (!m.forecast_c_b().empty()) j[kForecastKey] = dds::forecastJson<ordered_json>(m);
  if (m.period() > 0.0) j[kTimingKey] = timingJson({m.period(), m.deadline_periods()});
  return j.dump();
}
// The recorded forecast into m, removed from j (older rows have none: m's stays empty).
void takeForecast(ordered_json& j, cstr::msg::ControllerStatus& m) {
  if (!j.is_object() || !j.contains(kForecastKey)) return;
  const auto f = j[kForecastKey];
  j.erase(std::string(kForecastKey));
  if (!f.is_object()) return;
  m.forecast_seq(f.value("seq", uint64_t{0}));
  m.forecast_from(f.value("from", 0.0));
  m.forecast_step(f.value("step", 0.0));
  if (const auto c = f.find("c_b"); c != f.end() && c->is_array())
    for (const auto& v : *c)
      if (v.is_number() && m.forecast_c_b().size() < cstr::kMaxForecastPoints)
        m.forecast_c_b().push_back(v.get<double>());
}
// The recorded timing into m, removed from j (older rows have none: m's stays 0).
void takeTiming(ordered_json& j, cstr::msg::ControllerStatus& m) {
  if (const auto t = recordedTiming(j)) {
    m.period(t->period);
    m.deadline_periods(t->deadline_periods);
  }
  if (j.is_object()) j.erase(std::string(kTimingKey));
}
// The value of annotation `key`, removed from the parameters (nullopt: not recorded).
std::optional<double> takeAnnotation(std::vector<cstr::msg::Parameter>& ps, std::string_view key) {
  const auto it = std::find_if(ps.begin(), ps.end(), [&](const auto& p) { return p.name() == key; });
  if (it == ps.end()) return std::nullopt;
  const double v = it->value();
  ps.erase(it);
  return v;
}
std::string str(const Statement& s, int c) { return std::string(s.text(c)); }
uint64_t u64(const Statement& s, int c) { return static_cast<uint64_t>(s.i64(c)); }
}  // namespace

void encode(RowBuilder& b, const cstr::msg::Measurement& m) {
  b.u(m.seq())
      .r(m.model_time())
      .i(m.wall_time_ns())
      .r(m.c_a())
      .r(m.c_b())
      .r(m.c_af())
      .r(m.setpoint())
      .r(m.u_applied())
      .t(m.applied_controller())
      .u(m.applied_command_seq())
      .t(dds::wire::recordName(m.mode()));
}
void encode(RowBuilder& b, const cstr::msg::Command& m) {
  b.u(m.answers_seq())
      .r(m.u())
      .t(m.controller_id())
      .u(m.epoch())
      .b(m.active())
      .i(m.wall_time_ns())
      .i(m.measurement_wall_ns());
}
void encode(RowBuilder& b, const cstr::msg::Setpoint& m) { b.r(m.value()).t(m.requested_by()).u(m.request_id()); }
void encode(RowBuilder& b, const cstr::msg::ActiveController& m) {
  b.t(m.controller_id()).u(m.epoch()).t(m.requested_by()).t(m.reason()).i(m.wall_time_ns());
}
void encode(RowBuilder& b, const cstr::msg::ControllerStatus& m) {
  b.t(m.controller_id())
      .t(m.algorithm())
      .t(dds::wire::recordName(m.role()))
      .u(m.epoch())
      .i(m.strength())
      .t(statusParametersJson(m))
      .u(m.last_answered_seq())
      .r(m.last_u())
      .u(m.commands_sent())
      .u(m.last_request_id())
      .b(m.last_request_ok())
      .t(m.last_request_message())
      .i(m.wall_time_ns());
}
// A forced tuning (past the stability bounds) is recorded as "_force": 1 in the parameters' JSON
// (schema.hpp, kForcedKey), and its older rows read back as not forced.
void encode(RowBuilder& b, const cstr::msg::Tuning& m) {
  auto ps = m.parameters();
  if (m.force()) ps.push_back(requests::parameter(std::string(kForcedKey), 1.0));
  b.t(m.controller_id()).u(m.request_id()).t(parametersJson(ps));
}
void encode(RowBuilder& b, const cstr::msg::Disturbance& m) { b.r(m.c_af()).t(m.requested_by()).u(m.request_id()); }
void encode(RowBuilder& b, const cstr::msg::Event& m) {
  b.t(m.source())
      .u(m.seq())
      .i(m.wall_time_ns())
      .r(m.model_time())
      .u(m.sample())
      .t(dds::wire::recordName(m.severity()))
      .t(m.code())
      .t(m.text())
      .r(m.value());
}
void encode(RowBuilder& b, const cstr::msg::Request& m) {
  // The text form (cstrctl's words): the table's columns did not change with the typed wire.
  const auto text = requests::toText(m);
  b.t(m.client_id()).u(m.request_id()).t(text.command).t(ordered_json(text.args).dump());
}
void encode(RowBuilder& b, const cstr::msg::Reply& m) {
  b.t(m.client_id()).u(m.request_id()).b(m.ok()).i(static_cast<int64_t>(m.code())).t(m.message()).t(m.body_json());
}

void decode(const Statement& s, cstr::msg::Measurement& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.seq(u64(s, c++));
  m.model_time(s.real(c++));
  m.wall_time_ns(s.i64(c++));
  m.c_a(s.real(c++));
  m.c_b(s.real(c++));
  m.c_af(s.real(c++));
  m.setpoint(s.real(c++));
  m.u_applied(s.real(c++));
  m.applied_controller(str(s, c++));
  m.applied_command_seq(u64(s, c++));
  m.mode(parseMode(s.text(c++)));
}
void decode(const Statement& s, cstr::msg::Command& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.answers_seq(u64(s, c++));
  m.u(s.real(c++));
  m.controller_id(str(s, c++));
  m.epoch(static_cast<uint32_t>(s.i64(c++)));
  m.active(s.i64(c++) != 0);
  m.wall_time_ns(s.i64(c++));
  m.measurement_wall_ns(s.i64(c++));
}
void decode(const Statement& s, cstr::msg::Setpoint& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.value(s.real(c++));
  m.requested_by(str(s, c++));
  m.request_id(u64(s, c++));
}
void decode(const Statement& s, cstr::msg::ActiveController& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.controller_id(str(s, c++));
  m.epoch(static_cast<uint32_t>(s.i64(c++)));
  m.requested_by(str(s, c++));
  m.reason(str(s, c++));
  m.wall_time_ns(s.i64(c++));
}
void decode(const Statement& s, cstr::msg::ControllerStatus& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.controller_id(str(s, c++));
  m.algorithm(str(s, c++));
  m.role(parseRole(s.text(c++)));
  m.epoch(static_cast<uint32_t>(s.i64(c++)));
  m.strength(static_cast<int32_t>(s.i64(c++)));
  auto j = ordered_json::parse(s.text(c++), nullptr, false);
  takeForecast(j, m);
  takeTiming(j, m);
  auto ps = parseParameters(j);
  m.target_c_b(takeAnnotation(ps, kTargetKey).value_or(std::nan("")));
  m.parameters(ps);
  m.last_answered_seq(u64(s, c++));
  m.last_u(s.real(c++));
  m.commands_sent(u64(s, c++));
  m.last_request_id(u64(s, c++));
  m.last_request_ok(s.i64(c++) != 0);
  m.last_request_message(str(s, c++));
  m.wall_time_ns(s.i64(c++));
}
void decode(const Statement& s, cstr::msg::Tuning& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.controller_id(str(s, c++));
  m.request_id(u64(s, c++));
  auto ps = parseParameters(ordered_json::parse(s.text(c++), nullptr, false));
  m.force(takeAnnotation(ps, kForcedKey).value_or(0.0) != 0.0);
  m.parameters(ps);
}
void decode(const Statement& s, cstr::msg::Disturbance& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.c_af(s.real(c++));
  m.requested_by(str(s, c++));
  m.request_id(u64(s, c++));
}
void decode(const Statement& s, cstr::msg::Event& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.source(str(s, c++));
  m.seq(u64(s, c++));
  m.wall_time_ns(s.i64(c++));
  m.model_time(s.real(c++));
  m.sample(u64(s, c++));
  m.severity(parseSeverity(s.text(c++)));
  m.code(str(s, c++));
  m.text(str(s, c++));
  m.value(s.real(c++));
}
void decode(const Statement& s, cstr::msg::Request& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.client_id(str(s, c++));
  // A replayed request is asked by the replay (its default participant name, so a secured replay
  // domain's supervisor finds it its certificate's CN), not by the person recorded: the row keeps
  // no identity, and the replay must not speak for anyone.
  m.requester().user("replay");
  m.requester().tool("historian-replay");
  m.request_id(u64(s, c++));
  const std::string command = str(s, c++);
  std::vector<std::string> args;
  const auto j = ordered_json::parse(s.text(c++), nullptr, false);
  if (j.is_array())
    for (const auto& a : j)
      if (a.is_string()) args.push_back(a.get<std::string>());
  uint32_t timeout_ms = 0;
  try {
    m.args(requests::fromText(command, args, &timeout_ms));
    m.timeout_ms(timeout_ms);
  } catch (const ParameterError&) {
    // A request the supervisor refused as not understood (an unknown command, a bad argument):
    // replayed as a kind no supervisor knows, so it is refused again, as bad request.
    m.args(msg::RequestArgs{});
    m.args()._d() = static_cast<msg::RequestKind>(requests::kUnknownKind);
  }
}
void decode(const Statement& s, cstr::msg::Reply& m) {
  int c = kFirstFieldColumn;
  m.loop_id(str(s, kLoopIdColumn));
  m.client_id(str(s, c++));
  m.request_id(u64(s, c++));
  m.ok(s.i64(c++) != 0);
  // The column holds the ReplyCode's value (the same numbers as the old `long code`); the enum's
  // underlying type is fixed, so an out-of-range number from a damaged row is not undefined.
  m.code(static_cast<cstr::msg::ReplyCode>(static_cast<uint32_t>(s.i64(c++))));
  m.message(str(s, c++));
  m.body_json(str(s, c++));
}

}  // namespace cstr::historian
