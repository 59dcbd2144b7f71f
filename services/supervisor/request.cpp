#include "request.hpp"

#include "cstr/controller_factory.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

namespace cstr::supervisor {

std::string fmt(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::optional<int> severityLevel(std::string_view name) {
  static constexpr std::string_view kNames[] = {"info", "warning", "alarm", "critical"};
  for (int i = 0; i < 4; ++i)
    if (name == kNames[i]) return i;
  return std::nullopt;
}

namespace {

/// cstr::parseFiniteNumber, its refusal as a BadRequest (reply REPLY_BAD_REQUEST).
double finiteNumber(const std::string& what, const std::string& text) {
  try {
    return cstr::parseFiniteNumber(what, text);
  } catch (const ParameterError& e) {
    throw BadRequest(e.what());
  }
}

void requireCount(const std::string& command, const std::vector<std::string>& args, std::size_t lo, std::size_t hi,
                  const std::string& usage) {
  if (args.size() < lo || args.size() > hi)
    throw BadRequest(command + " takes " + usage + "; got " + std::to_string(args.size()) + " argument(s)");
}

/// "key=value" -> (key, value text); the key may be absent ("=value" is refused).
std::pair<std::string, std::string> splitKeyValue(const std::string& arg) {
  const auto eq = arg.find('=');
  if (eq == std::string::npos) return {"", arg};
  return {arg.substr(0, eq), arg.substr(eq + 1)};
}

}  // namespace

ParsedRequest parseRequest(const std::string& command, const std::vector<std::string>& raw_args) {
  if (raw_args.size() > kMaxArgs)
    throw BadRequest("too many arguments (" + std::to_string(raw_args.size()) + "); allowed: at most " +
                     std::to_string(kMaxArgs));
  for (const auto& a : raw_args)
    if (a.size() > kMaxArgLength)
      throw BadRequest("argument '" + printable(a) + "' is too long; allowed: " + std::to_string(kMaxArgLength) +
                       " characters");

  ParsedRequest r;
  std::vector<std::string> args = raw_args;
  // cstrctl appends its own patience as the last argument; the plant decides how long a change takes.
  if (!args.empty() && args.back().rfind("timeout_ms=", 0) == 0) {
    const auto text = args.back().substr(11);
    const auto v = parseNumber(text);
    if (!v || !std::isfinite(*v) || *v < 1.0 || *v > 600000.0 || std::floor(*v) != *v)
      throw BadRequest("timeout_ms = '" + printable(text) + "' is invalid; allowed: an integer in [1, 600000]");
    r.timeout = std::chrono::milliseconds(static_cast<int64_t>(*v));
    args.pop_back();
  }

  if (command == "status") {
    requireCount(command, args, 0, 0, "no arguments");
    r.command = StatusCmd{};
  } else if (command == "controllers") {
    requireCount(command, args, 0, 0, "no arguments");
    r.command = ControllersCmd{};
  } else if (command == "events") {
    requireCount(command, args, 0, 3, "at most last=N, severity=LEVEL and code=PREFIX");
    EventsCmd e;
    std::set<std::string> seen;
    for (const auto& arg : args) {
      auto [key, text] = splitKeyValue(arg);
      if (key.empty()) key = "last";  // the old form: a bare N
      if (!seen.insert(key).second) throw BadRequest("events: '" + printable(key) + "' is given twice");
      if (key == "last") {
        const auto v = parseNumber(text);
        if (!v || !(*v >= 1.0 && *v <= static_cast<double>(kMaxEvents)) || std::floor(*v) != *v)
          throw BadRequest("events: last = '" + printable(text) + "' is invalid; allowed: an integer in [1, " +
                           std::to_string(kMaxEvents) + "]");
        e.last = static_cast<std::size_t>(*v);
      } else if (key == "severity") {
        const auto level = severityLevel(text);
        if (!level)
          throw BadRequest("events: severity = '" + printable(text) +
                           "' is invalid; allowed: info, warning, alarm, critical");
        e.min_severity = *level;
      } else if (key == "code") {
        if (!text.empty() && !validCode(text))
          throw BadRequest("events: code = '" + printable(text) +
                           "' is invalid; allowed: up to 64 characters of [A-Za-z0-9_.-] (a code or its prefix)");
        e.code_prefix = text;
      } else {
        throw BadRequest("events: unknown argument '" + printable(key) + "'; allowed: last=N, severity=LEVEL, code=PREFIX");
      }
    }
    r.command = e;
  } else if (command == "alarms") {
    requireCount(command, args, 0, 0, "no arguments");
    r.command = AlarmsCmd{};
  } else if (command == "ack") {
    requireCount(command, args, 1, 1, "one argument, the alarm's id or code");
    const auto& a = args[0];
    if (!validCode(a))
      throw BadRequest("ack: alarm '" + printable(a) + "' is invalid; allowed: its id (a number) or its code");
    r.command = AckCmd{a};
  } else if (command == "swap") {
    requireCount(command, args, 1, 1, "one argument, the controller id");
    if (!validIdentifier(args[0]))
      throw BadRequest("swap: controller id '" + printable(args[0]) +
                       "' is invalid; allowed: 1..32 characters of [A-Za-z0-9_-]");
    r.command = SwapCmd{args[0]};
  } else if (command == "setpoint") {
    requireCount(command, args, 1, 1, "one argument, the C_B setpoint in mol/L");
    r.command = SetpointCmd{finiteNumber("setpoint C_B", args[0])};
  } else if (command == "disturb") {
    requireCount(command, args, 1, 1, "one argument, caf=VALUE in mol/L");
    auto [key, text] = splitKeyValue(args[0]);
    if (!key.empty() && key != "caf")
      throw BadRequest("disturb: unknown quantity '" + printable(key) + "'; allowed: caf=VALUE (feed C_Af in mol/L)");
    r.command = DisturbCmd{finiteNumber("disturbance C_Af", text)};
  } else if (command == "tune") {
    requireCount(command, args, 2, kMaxArgs, "a controller id and at least one key=value");
    TuneCmd t;
    if (!validIdentifier(args[0]))
      throw BadRequest("tune: controller id '" + printable(args[0]) +
                       "' is invalid; allowed: 1..32 characters of [A-Za-z0-9_-]");
    t.controller = args[0];
    std::set<std::string> seen;
    for (std::size_t i = 1; i < args.size(); ++i) {
      auto [key, text] = splitKeyValue(args[i]);
      if (key.empty() || args[i].find('=') == std::string::npos)
        throw BadRequest("tune: '" + printable(args[i]) + "' is not key=value");
      if (!validIdentifier(key)) throw BadRequest("tune: parameter name '" + printable(key) + "' is invalid");
      if (!seen.insert(key).second) throw BadRequest("tune: parameter '" + key + "' is given twice");
      // A choice key takes a word, which the controller checks; every other key a finite number.
      if (!cstr::takesChoice(key)) {
        t.parameters.push_back({key, finiteNumber("tune: value of " + key, text), ""});
      } else if (validIdentifier(text)) {
        t.parameters.push_back({key, 0.0, text});
      } else {
        throw BadRequest("tune: value of " + key + " '" + printable(text) + "' is not a word");
      }
    }
    r.command = std::move(t);
  } else {
    throw BadRequest("unknown command '" + printable(command) +
                     "'; allowed: status, controllers, events, alarms, ack, swap, setpoint, disturb, tune");
  }
  return r;
}

}  // namespace cstr::supervisor
