#pragma once
// The typed request (idl/Request.idl) built by its clients, and its text form: the operator's
// words for each kind, as cstrctl's command line and the historian's request table write them.
// The text form is read back only by the historian (rows recorded before the wire was typed
// carry it) and the fuzz target; nothing on the wire is text any more.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "Request.h"
#include "cstr/controller_factory.hpp"
#include "cstr/identifiers.hpp"

namespace cstr::requests {

inline constexpr std::size_t kMaxParameters = 63;  // a tuning request's key=value pairs
inline constexpr uint32_t kMaxTimeoutMs = 600000;
inline constexpr uint32_t kDefaultTimeoutMs = 5000;
/// A discriminator no kind has: what a recorded request that was never understood replays as.
inline constexpr uint32_t kUnknownKind = 0xFFFFFFFFU;

/// "status" .. "tune"; "" for a discriminator no client of this version writes.
inline std::string_view kindName(msg::RequestKind kind) {
  switch (kind) {
    case msg::REQUEST_STATUS: return "status";
    case msg::REQUEST_CONTROLLERS: return "controllers";
    case msg::REQUEST_EVENTS: return "events";
    case msg::REQUEST_ALARMS: return "alarms";
    case msg::REQUEST_ACK: return "ack";
    case msg::REQUEST_SWAP: return "swap";
    case msg::REQUEST_SETPOINT: return "setpoint";
    case msg::REQUEST_DISTURB: return "disturb";
    case msg::REQUEST_TUNE: return "tune";
    case msg::REQUEST_NOTICE: return "notice";
  }
  return "";
}
/// kindName, or "kind N" for an unknown one (for messages and the historian's command column).
inline std::string kindText(msg::RequestKind kind) {
  const auto n = kindName(kind);
  return n.empty() ? "kind " + std::to_string(static_cast<uint32_t>(kind)) : std::string(n);
}
inline constexpr std::string_view kKindNames =
    "status, controllers, events, alarms, ack, swap, setpoint, disturb, tune, notice";

inline constexpr std::string_view kSeverityNames[] = {"info", "warning", "alarm", "critical"};
/// "info" .. "critical" as the wire Severity; nullopt otherwise.
inline std::optional<msg::Severity> severityFromName(std::string_view name) {
  for (uint32_t i = 0; i < 4; ++i)
    if (name == kSeverityNames[i]) return static_cast<msg::Severity>(i);
  return std::nullopt;
}

inline msg::RequestArgs noArguments(msg::RequestKind kind) {
  msg::RequestArgs a;
  a.no_arguments(true);
  a._d(kind);  // status, controllers and alarms share the empty case
  return a;
}
inline msg::RequestArgs status() { return noArguments(msg::REQUEST_STATUS); }
inline msg::RequestArgs controllers() { return noArguments(msg::REQUEST_CONTROLLERS); }
inline msg::RequestArgs alarms() { return noArguments(msg::REQUEST_ALARMS); }
inline msg::RequestArgs events(uint32_t last, msg::Severity min_severity = msg::SEVERITY_INFO,
                               std::string code_prefix = "") {
  msg::EventsArgs e;
  e.last(last);
  e.min_severity(min_severity);
  e.code_prefix(std::move(code_prefix));
  msg::RequestArgs a;
  a.events(e);
  return a;
}
inline msg::RequestArgs ack(std::string alarm) {
  msg::AckArgs k;
  k.alarm(std::move(alarm));
  msg::RequestArgs a;
  a.ack(k);
  return a;
}
inline msg::RequestArgs swap(std::string controller) {
  msg::SwapArgs s;
  s.controller(std::move(controller));
  msg::RequestArgs a;
  a.swap(s);
  return a;
}
inline msg::RequestArgs setpoint(double c_b) {
  msg::SetpointArgs s;
  s.value(c_b);
  msg::RequestArgs a;
  a.setpoint(s);
  return a;
}
inline msg::RequestArgs disturb(double c_af) {
  msg::DisturbArgs d;
  d.c_af(c_af);
  msg::RequestArgs a;
  a.disturb(d);
  return a;
}
/// One tuning parameter: a number, or a named choice (switching=sign) in `text`.
inline msg::Parameter parameter(std::string name, double value, std::string text = "") {
  msg::Parameter p;
  p.name(std::move(name));
  p.value(value);
  p.text(std::move(text));
  return p;
}
inline msg::RequestArgs tune(std::string controller, std::vector<msg::Parameter> parameters, bool force = false) {
  msg::TuneArgs t;
  t.controller(std::move(controller));
  t.parameters(std::move(parameters));
  t.force(force);
  msg::RequestArgs a;
  a.tune(t);
  return a;
}

/// A tool's security notice, recorded by the supervisor as its event `code`.
inline msg::RequestArgs notice(std::string code, std::string text) {
  msg::NoticeArgs n;
  n.code(std::move(code));
  n.text(std::move(text));
  msg::RequestArgs a;
  a.notice(n);
  return a;
}

/// The text form of a request: the command and its arguments as cstrctl's command line has them
/// (setpoint 0.9, disturb caf=10, tune pid kp=1 switching=sat, events last=50 severity=warning),
/// then timeout_ms=N when the request has its own.
struct Text {
  std::string command;
  std::vector<std::string> args;
};

/// The shortest text that reads back as the same double (0.9, not 0.90000000000000002).
inline std::string numberText(double v) {
  char buf[32];
  for (int digits = 15; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;  // nan and inf print as themselves
}

inline Text toText(const msg::Request& r) {
  const auto& a = r.args();
  Text t{kindText(a._d()), {}};
  switch (a._d()) {
    case msg::REQUEST_EVENTS: {
      t.args.push_back("last=" + std::to_string(a.events().last()));
      const auto s = static_cast<uint32_t>(a.events().min_severity());
      if (s != 0) t.args.push_back("severity=" + (s < 4 ? std::string(kSeverityNames[s]) : std::to_string(s)));
      if (!a.events().code_prefix().empty()) t.args.push_back("code=" + a.events().code_prefix());
      break;
    }
    case msg::REQUEST_ACK: t.args.push_back(a.ack().alarm()); break;
    case msg::REQUEST_SWAP: t.args.push_back(a.swap().controller()); break;
    case msg::REQUEST_SETPOINT: t.args.push_back(numberText(a.setpoint().value())); break;
    case msg::REQUEST_DISTURB: t.args.push_back("caf=" + numberText(a.disturb().c_af())); break;
    case msg::REQUEST_TUNE:
      t.args.push_back(a.tune().controller());
      for (const auto& p : a.tune().parameters())
        t.args.push_back(p.name() + "=" +
                         (takesChoice(p.name()) || !p.text().empty() ? p.text() : numberText(p.value())));
      if (a.tune().force()) t.args.push_back("--force");
      break;
    case msg::REQUEST_NOTICE:
      t.args.push_back(a.notice().code());
      t.args.push_back(a.notice().text());
      break;
    default: break;
  }
  if (r.timeout_ms() != 0) t.args.push_back("timeout_ms=" + std::to_string(r.timeout_ms()));
  return t;
}

/// The typed arguments of a text form (syntax only: the supervisor checks ranges and names).
/// Throws ParameterError naming the argument, its value and what is allowed. Also sets the
/// request's timeout_ms when the last argument is timeout_ms=N.
inline msg::RequestArgs fromText(const std::string& command, std::vector<std::string> args,
                                 uint32_t* timeout_ms = nullptr) {
  auto fail = [](const std::string& m) -> void { throw ParameterError(m); };
  auto count = [&](std::size_t lo, std::size_t hi, const std::string& usage) {
    if (args.size() < lo || args.size() > hi)
      fail(command + " takes " + usage + "; got " + std::to_string(args.size()) + " argument(s)");
  };
  auto split = [](const std::string& arg) -> std::pair<std::string, std::string> {
    const auto eq = arg.find('=');
    if (eq == std::string::npos) return {"", arg};
    return {arg.substr(0, eq), arg.substr(eq + 1)};
  };
  auto integer = [&](const std::string& field, const std::string& text, double lo, double hi) {
    const auto v = parseNumber(text);
    if (!v || !(*v >= lo && *v <= hi) || std::floor(*v) != *v)
      fail(field + " = '" + printable(text) + "' is invalid; allowed: an integer in [" + numberText(lo) + ", " +
           numberText(hi) + "]");
    return static_cast<uint32_t>(*v);
  };
  if (args.size() > kMaxParameters + 1)
    fail("too many arguments (" + std::to_string(args.size()) + "); allowed: at most " +
         std::to_string(kMaxParameters + 1));
  if (!args.empty() && args.back().rfind("timeout_ms=", 0) == 0) {
    const uint32_t t = integer("timeout_ms", args.back().substr(11), 1, kMaxTimeoutMs);
    if (timeout_ms != nullptr) *timeout_ms = t;
    args.pop_back();
  }
  if (command == "status" || command == "controllers" || command == "alarms") {
    count(0, 0, "no arguments");
    return noArguments(command == "status"   ? msg::REQUEST_STATUS
                       : command == "alarms" ? msg::REQUEST_ALARMS
                                             : msg::REQUEST_CONTROLLERS);
  }
  if (command == "events") {
    count(0, 3, "at most last=N, severity=LEVEL and code=PREFIX");
    uint32_t last = 50;
    msg::Severity severity = msg::SEVERITY_INFO;
    std::string prefix;
    std::set<std::string> seen;
    for (const auto& arg : args) {
      auto [key, text] = split(arg);
      if (key.empty()) key = "last";  // the old form: a bare N
      if (!seen.insert(key).second) fail("events: '" + printable(key) + "' is given twice");
      if (key == "last") {
        last = integer("events: last", text, 1, 1000);
      } else if (key == "severity") {
        const auto level = severityFromName(text);
        if (!level)
          fail("events: severity = '" + printable(text) + "' is invalid; allowed: info, warning, alarm, critical");
        severity = *level;
      } else if (key == "code") {
        prefix = text;
      } else {
        fail("events: unknown argument '" + printable(key) + "'; allowed: last=N, severity=LEVEL, code=PREFIX");
      }
    }
    return events(last, severity, prefix);
  }
  if (command == "ack") {
    count(1, 1, "one argument, the alarm's id or code");
    return ack(args[0]);
  }
  if (command == "swap") {
    count(1, 1, "one argument, the controller id");
    return swap(args[0]);
  }
  if (command == "setpoint") {
    count(1, 1, "one argument, the C_B setpoint in mol/L");
    const auto v = parseNumber(args[0]);
    if (!v) fail("setpoint C_B = '" + printable(args[0]) + "' is not a number; allowed: a finite number");
    return setpoint(*v);
  }
  if (command == "disturb") {
    count(1, 1, "one argument, caf=VALUE in mol/L");
    auto [key, text] = split(args[0]);
    if (!key.empty() && key != "caf")
      fail("disturb: unknown quantity '" + printable(key) + "'; allowed: caf=VALUE (feed C_Af in mol/L)");
    const auto v = parseNumber(text);
    if (!v) fail("disturbance C_Af = '" + printable(text) + "' is not a number; allowed: a finite number");
    return disturb(*v);
  }
  if (command == "tune") {
    count(2, kMaxParameters + 1, "a controller id and at least one key=value");
    std::vector<msg::Parameter> ps;
    for (std::size_t i = 1; i < args.size(); ++i) {
      auto [key, text] = split(args[i]);
      if (key.empty() || args[i].find('=') == std::string::npos)
        fail("tune: '" + printable(args[i]) + "' is not key=value");
      // A choice key (switching=sat) takes a word, as cstrctl sends it; every other key a number,
      // or the text that was not one (the supervisor refuses it, as it did when it was recorded).
      const auto v = takesChoice(key) ? std::nullopt : parseNumber(text);
      ps.push_back(v ? parameter(key, *v) : parameter(key, 0.0, text));
    }
    return tune(args[0], std::move(ps));
  }
  if (command == "notice") {
    count(2, 2, "a code and a text");
    return notice(args[0], args[1]);
  }
  fail("unknown command '" + printable(command) + "'; allowed: " + std::string(kKindNames));
  return {};
}

}  // namespace cstr::requests
