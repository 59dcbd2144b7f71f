#include "request.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "cstr/controller_factory.hpp"
#include "cstr/dds/requests.hpp"

namespace cstr::supervisor {

namespace {

/// The shared number check (cstr/identifiers.hpp), its refusal as a BadRequest.
double finite(const std::string& field, double v) {
  try {
    return cstr::requireNumber(field, v);
  } catch (const ParameterError& e) {
    throw BadRequest(e.what());
  }
}

void requireId(const std::string& field, const std::string& id) {
  if (!validIdentifier(id))
    throw BadRequest(field + " '" + printable(id) + "' is invalid; allowed: " + kIdentifierRule);
}

/// kNoticeCodes as a list, for the refusal.
std::string noticeCodes() {
  std::string list;
  for (const auto c : kNoticeCodes) list += (list.empty() ? "" : ", ") + std::string(c);
  return list;
}

}  // namespace

ParsedRequest validateRequest(const cstr::msg::Request& request) {
  ParsedRequest r;
  // The client's patience; the plant decides how long a change takes. 0: the client left it to us.
  if (request.timeout_ms() != 0) {
    if (request.timeout_ms() > requests::kMaxTimeoutMs)
      throw BadRequest("timeout_ms = " + std::to_string(request.timeout_ms()) + " is out of range; allowed: [1, " +
                       std::to_string(requests::kMaxTimeoutMs) + "] (0 for the default, " +
                       std::to_string(requests::kDefaultTimeoutMs) + ")");
    r.timeout = std::chrono::milliseconds(request.timeout_ms());
  }
  const auto& a = request.args();
  switch (a._d()) {
    case msg::REQUEST_STATUS: r.command = StatusCmd{}; break;
    case msg::REQUEST_CONTROLLERS: r.command = ControllersCmd{}; break;
    case msg::REQUEST_ALARMS: r.command = AlarmsCmd{}; break;
    case msg::REQUEST_EVENTS: {
      const auto& e = a.events();
      if (e.last() < 1 || e.last() > kMaxEvents)
        throw BadRequest("events: last = " + std::to_string(e.last()) +
                         " is out of range; allowed: an integer in [1, " + std::to_string(kMaxEvents) + "]");
      const auto severity = static_cast<uint32_t>(e.min_severity());
      if (severity > static_cast<uint32_t>(msg::SEVERITY_CRITICAL))
        throw BadRequest("events: severity = " + std::to_string(severity) +
                         " is invalid; allowed: info, warning, alarm, critical");
      if (!e.code_prefix().empty() && !validCode(e.code_prefix()))
        throw BadRequest("events: code = '" + printable(e.code_prefix()) + "' is invalid; allowed: " + kCodeRule +
                         " (a code or its prefix)");
      r.command = EventsCmd{e.last(), static_cast<int>(severity), e.code_prefix()};
      break;
    }
    case msg::REQUEST_ACK:
      if (!validCode(a.ack().alarm()))
        throw BadRequest("ack: alarm '" + printable(a.ack().alarm()) +
                         "' is invalid; allowed: its id (a number) or its code");
      r.command = AckCmd{a.ack().alarm()};
      break;
    case msg::REQUEST_SWAP:
      requireId("swap: controller id", a.swap().controller());
      r.command = SwapCmd{a.swap().controller()};
      break;
    case msg::REQUEST_SETPOINT: r.command = SetpointCmd{finite("setpoint C_B", a.setpoint().value())}; break;
    case msg::REQUEST_DISTURB: r.command = DisturbCmd{finite("disturbance C_Af", a.disturb().c_af())}; break;
    case msg::REQUEST_TUNE: {
      const auto& t = a.tune();
      requireId("tune: controller id", t.controller());
      if (t.parameters().empty() || t.parameters().size() > kMaxParameters)
        throw BadRequest("tune: " + std::to_string(t.parameters().size()) + " parameter(s); allowed: 1.." +
                         std::to_string(kMaxParameters));
      TuneCmd cmd;
      cmd.controller = t.controller();
      cmd.force = t.force();
      std::set<std::string> seen;
      for (const auto& p : t.parameters()) {
        if (!validIdentifier(p.name()))
          throw BadRequest("tune: parameter name '" + printable(p.name()) + "' is invalid");
        if (!seen.insert(p.name()).second) throw BadRequest("tune: parameter '" + p.name() + "' is given twice");
        // A choice key takes a word, which the controller checks; every other key a finite number.
        if (!cstr::takesChoice(p.name())) {
          if (!p.text().empty())
            throw BadRequest("tune: value of " + p.name() + " = '" + printable(p.text()) +
                             "' is not a number; allowed: a finite number");
          cmd.parameters.push_back({p.name(), finite("tune: value of " + p.name(), p.value()), ""});
        } else if (validIdentifier(p.text())) {
          cmd.parameters.push_back({p.name(), 0.0, p.text()});
        } else {
          throw BadRequest("tune: value of " + p.name() + " '" + printable(p.text()) + "' is not a word");
        }
      }
      r.command = std::move(cmd);
      break;
    }
    case msg::REQUEST_NOTICE: {
      const auto& n = a.notice();
      if (std::find(std::begin(kNoticeCodes), std::end(kNoticeCodes), n.code()) == std::end(kNoticeCodes))
        throw BadRequest("notice: code '" + printable(n.code()) + "' is unknown; allowed: " + noticeCodes());
      if (n.text().empty() || n.text().size() > kMaxTextLength)
        throw BadRequest("notice: text of " + std::to_string(n.text().size()) + " characters; allowed: 1.." +
                         std::to_string(kMaxTextLength));
      r.command = NoticeCmd{n.code(), printable(n.text(), kMaxTextLength)};
      break;
    }
    default:
      throw BadRequest("unknown request " + requests::kindText(a._d()) +
                       "; allowed: " + std::string(requests::kKindNames));
  }
  return r;
}

}  // namespace cstr::supervisor
