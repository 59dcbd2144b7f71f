#include "api.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>
#include <arpa/inet.h>

#include <nlohmann/json.hpp>

#include "cstr/identifiers.hpp"
#include "cstr/validation.hpp"
#include "cstr/feed_range.hpp"

namespace cstr::hmi {

std::string printable(const std::string& text, std::size_t max) { return cstr::printable(text, max); }

namespace {

using json = nlohmann::json;

std::string shortNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::vector<std::string> split(const std::string& path) {
  std::vector<std::string> parts;
  std::size_t i = 1;
  while (i <= path.size()) {
    const auto j = path.find('/', i);
    parts.push_back(path.substr(i, j == std::string::npos ? std::string::npos : j - i));
    if (j == std::string::npos) break;
    i = j + 1;
  }
  return parts;
}

/// The page's files: a fixed list, so no request path ever reaches the file system.
const std::map<std::string, std::pair<std::string, std::string>>& files() {
  static const std::map<std::string, std::pair<std::string, std::string>> m{
      {"/", {"index.html", "text/html; charset=utf-8"}},
      {"/index.html", {"index.html", "text/html; charset=utf-8"}},
      {"/app.js", {"app.js", "text/javascript; charset=utf-8"}},
      {"/style.css", {"style.css", "text/css; charset=utf-8"}},
      {"/favicon.svg", {"favicon.svg", "image/svg+xml"}},
      {"/vendor/uPlot.iife.min.js", {"node_modules/uplot/dist/uPlot.iife.min.js", "text/javascript; charset=utf-8"}},
      {"/vendor/uPlot.min.css", {"node_modules/uplot/dist/uPlot.min.css", "text/css; charset=utf-8"}},
  };
  return m;
}

bool isPost(RouteKind k) {
  return k == RouteKind::Swap || k == RouteKind::Setpoint || k == RouteKind::Disturbance || k == RouteKind::Ack ||
         k == RouteKind::Tune;
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// One member of a JSON object, checked to be a finite number (not a bool, not a string).
std::variant<double, Answer> numberField(const json& body, const char* name, const std::string& range) {
  const auto it = body.find(name);
  if (it == body.end())
    return errorAnswer(400, std::string("field '") + name + "' is missing; allowed: a number in " + range);
  if (!it->is_number() || it->is_boolean())
    return errorAnswer(400, std::string("field '") + name + "' = " + printable(it->dump()) +
                                " is not a number; allowed: a number in " + range);
  const double v = it->get<double>();
  if (!std::isfinite(v))
    return errorAnswer(400, std::string("field '") + name + "' = " + printable(it->dump()) +
                                " is not finite; allowed: a number in " + range);
  return v;
}

/// Refuses members other than `allowed` (a typo must not pass as "nothing to change").
std::optional<Answer> onlyFields(const json& body, const std::vector<std::string>& allowed) {
  for (const auto& [k, v] : body.items())
    if (std::find(allowed.begin(), allowed.end(), k) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      return errorAnswer(400, "field '" + printable(k) + "' is unknown; allowed: " + (list.empty() ? "none" : list));
    }
  return std::nullopt;
}

/// {"controller": ID, "parameters": {"kc": 1.2, "switching": "sat"}, "force": false}: the same
/// request as `cstrctl tune ID kc=1.2 switching=sat [--force]`; the controller checks the values.
std::variant<SupervisorRequest, Answer> parseTune(const json& body) {
  if (auto e = onlyFields(body, {"controller", "parameters", "force"})) return *e;
  const auto id = body.find("controller");
  if (id == body.end()) return errorAnswer(400, "field 'controller' is missing; allowed: a controller id");
  if (!id->is_string() || !cstr::validIdentifier(id->get<std::string>()))
    return errorAnswer(400, "field 'controller' = " + printable(id->dump()) +
                                " is invalid; allowed: a controller id of 1..32 letters, digits, '-', '_'");
  const auto ps = body.find("parameters");
  const std::string range = "an object of 1.." + std::to_string(requests::kMaxParameters) + " name: number or word";
  if (ps == body.end() || !ps->is_object() || ps->empty() || ps->size() > requests::kMaxParameters)
    return errorAnswer(400, "field 'parameters' " + (ps == body.end() ? std::string("is missing") : "is invalid") +
                                "; allowed: " + range);
  std::vector<cstr::msg::Parameter> parameters;
  std::string summary;
  for (const auto& [name, value] : ps->items()) {
    if (!cstr::validIdentifier(name))
      return errorAnswer(400,
                         "parameter '" + printable(name) + "' is invalid; allowed: 1..32 letters, digits, '-', '_'");
    if (value.is_number() && !value.is_boolean() && std::isfinite(value.get<double>())) {
      parameters.push_back(requests::parameter(name, value.get<double>()));
      summary += " " + name + "=" + shortNumber(value.get<double>());
    } else if (value.is_string() && cstr::validIdentifier(value.get<std::string>())) {
      parameters.push_back(requests::parameter(name, 0.0, value.get<std::string>()));
      summary += " " + name + "=" + value.get<std::string>();
    } else {
      return errorAnswer(400, "parameter '" + name + "' = " + printable(value.dump()) +
                                  " is invalid; allowed: a finite number, or a word of letters, digits, '-', '_'");
    }
  }
  bool force = false;
  if (const auto f = body.find("force"); f != body.end()) {
    if (!f->is_boolean())
      return errorAnswer(400, "field 'force' = " + printable(f->dump()) + " is invalid; allowed: true or false");
    force = f->get<bool>();
  }
  SupervisorRequest s;
  s.args = requests::tune(id->get<std::string>(), std::move(parameters), force);
  s.summary = "tune " + id->get<std::string>() + summary + (force ? " (forced)" : "");
  return s;
}

}  // namespace

ListenAddress parseListen(const std::string& text) {
  const std::string allowed = "; allowed: ADDR:PORT, ADDR an IPv4 address or [IPv6], PORT in [0, 65535]";
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0)
    throw ParameterError("--listen = '" + printable(text) + "' is invalid" + allowed);
  ListenAddress l;
  l.address = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  if (port.empty() || port.size() > 5 ||
      !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }) || std::stoi(port) > 65535)
    throw ParameterError("--listen = '" + printable(text) + "': port '" + printable(port) + "' is invalid" + allowed);
  l.port = std::stoi(port);
  unsigned char buf[16];
  const bool v6 = l.address.size() > 2 && l.address.front() == '[' && l.address.back() == ']';
  const bool ok = v6 ? inet_pton(AF_INET6, l.address.substr(1, l.address.size() - 2).c_str(), buf) == 1
                     : inet_pton(AF_INET, l.address.c_str(), buf) == 1;
  if (!ok)
    throw ParameterError("--listen = '" + printable(text) + "': address '" + printable(l.address) + "' is invalid" +
                         allowed);
  return l;
}

bool ListenAddress::loopback() const { return address.rfind("127.", 0) == 0 || address == "[::1]"; }

std::vector<std::string> ListenAddress::hostNames() const {
  if (address == "0.0.0.0" || address == "[::]") return {};
  if (loopback()) return {address, "localhost"};
  return {address};
}

Answer errorAnswer(int status, const std::string& message) {
  Answer a;
  a.status = status;
  a.body =
      json{{"ok", false}, {"status", status}, {"error", message}}.dump(-1, ' ', false, json::error_handler_t::replace);
  a.www_authenticate = status == 401;
  return a;
}

Api::Api(UserTable users, std::vector<std::string> loops, Policy policy, AdmissionLimits limits)
    : users_(std::make_shared<const UserTable>(std::move(users))),
      loops_(std::move(loops)),
      policy_(std::move(policy)),
      throttle_(std::make_unique<LoginThrottle>(limits)) {}

std::shared_ptr<const UserTable> Api::users() const {
  const std::lock_guard<std::mutex> lock(users_mutex_);
  return users_;
}

void Api::replaceUsers(UserTable users) const {
  auto table = std::make_shared<const UserTable>(std::move(users));
  const std::lock_guard<std::mutex> lock(users_mutex_);
  users_ = std::move(table);
}

std::variant<Admitted, Answer> Api::admit(const HttpRequest& r) const {
  // The path, decoded by the adapter: no dot segments, empty segments, backslashes or control
  // characters, whatever the route (a file name never comes from it anyway).
  const std::string& p = r.path;
  if (p.empty() || p[0] != '/' || p.size() > 256)
    return errorAnswer(400,
                       "path '" + printable(p) + "' is invalid; allowed: an absolute path of at most 256 characters");
  for (const char c : p)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f || c == '\\')
      return errorAnswer(400, "path '" + printable(p) + "' has a character outside printable ASCII or a backslash");
  const auto parts = split(p);
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (parts[i] == "." || parts[i] == ".." || (parts[i].empty() && i + 1 < parts.size()))
      return errorAnswer(400, "path '" + printable(p) + "' has an empty, '.' or '..' segment");
  if (auto refused = checkOrigin(r)) return *refused;

  Admitted a;
  if (auto f = files().find(p); f != files().end()) {
    if (r.method != "GET" && r.method != "HEAD")
      return errorAnswer(405, "method " + printable(r.method) + " on " + p + " is not allowed; allowed: GET");
    a.route = {RouteKind::File, "", "", f->second.first, f->second.second};
    return a;
  }
  if (parts.size() < 3 || parts[0] != "api" || parts[1] != "v1" || parts[2] != "loops")
    return errorAnswer(404, "no such resource '" + printable(p) + "'; the API is under /api/v1/loops (docs/hmi.md)");

  // Everything under the API needs a user.
  auto user = authenticate(r);
  if (auto* refused = std::get_if<Answer>(&user)) return *refused;
  a.user = std::get<User>(user);
  auto route_or = route(parts);
  if (auto* refused = std::get_if<Answer>(&route_or)) return *refused;
  a.route = std::get<Route>(route_or);
  if (auto refused = checkPost(r, a.route, *a.user)) return *refused;
  return a;
}

std::optional<Answer> Api::checkOrigin(const HttpRequest& r) const {
  // DNS rebinding: a page of another name resolved to us must not reach the API.
  const std::string host_name = lower(r.host.substr(
      0, r.host.rfind(':') == std::string::npos || r.host.back() == ']' ? std::string::npos : r.host.rfind(':')));
  if (!policy_.allowed_hosts.empty() &&
      std::find(policy_.allowed_hosts.begin(), policy_.allowed_hosts.end(), host_name) == policy_.allowed_hosts.end()) {
    std::string list;
    for (const auto& h : policy_.allowed_hosts) list += (list.empty() ? "" : ", ") + h;
    return errorAnswer(403, "Host '" + printable(r.host) + "' is not this server; allowed: " + list);
  }
  // Cross-origin requests are refused outright: only the page served from here may call us.
  const std::string self = std::string(r.tls ? "https://" : "http://") + lower(r.host);
  if (!r.origin.empty() && lower(r.origin) != self)
    return errorAnswer(403, "cross-origin request from '" + printable(r.origin) + "' refused; allowed: " + self);
  if (!r.sec_fetch_site.empty() && r.sec_fetch_site != "same-origin" && r.sec_fetch_site != "none")
    return errorAnswer(
        403, "cross-site request (Sec-Fetch-Site: " + printable(r.sec_fetch_site) + ") refused; allowed: same-origin");
  return std::nullopt;
}

std::variant<User, Answer> Api::authenticate(const HttpRequest& r) const {
  // A blocked address is answered before its token is looked at: it learns nothing by trying.
  if (const auto wait = throttle_->blocked(r.peer, r.received)) {
    auto a = errorAnswer(429, "too many failed logins from " + printable(r.peer) +
                                  "; allowed: " + std::to_string(throttle_->limit()) + " per minute; try again in " +
                                  std::to_string(wait->count()) + " s");
    a.retry_after_s = static_cast<int>(wait->count());
    return a;
  }
  const std::string& auth = r.authorization;
  std::optional<Answer> refused;
  if (auth.empty()) return errorAnswer(401, "no Authorization header; allowed: Authorization: Bearer TOKEN");
  if (lower(auth.substr(0, 7)) != "bearer ") {
    refused = errorAnswer(401, "Authorization scheme is not Bearer; allowed: Authorization: Bearer TOKEN");
  } else if (auto user = users()->authenticate(auth.substr(7))) {
    return *user;
  } else {
    refused = errorAnswer(401, "the token is not one of the --users file's");
  }
  // A missing header is a page that has not asked for the token yet; a wrong one is a try.
  if (throttle_->failed(r.peer, r.received))
    refused->security_event = "failed logins from " + printable(r.peer) + " reached " +
                              std::to_string(throttle_->limit()) + " in a minute: its requests get 429 for a while";
  return *refused;
}

std::variant<Route, Answer> Api::route(const std::vector<std::string>& parts) const {
  Route route;
  if (parts.size() == 3) {
    route.kind = RouteKind::Loops;
    return route;
  }
  const std::string& loop = parts[3];
  if (std::find(loops_.begin(), loops_.end(), loop) == loops_.end()) {
    std::string known;
    for (const auto& l : loops_) known += (known.empty() ? "" : ", ") + l;
    return errorAnswer(404, "loop '" + printable(loop) + "' is unknown; known: " + known);
  }
  route.loop = loop;
  static const std::map<std::string, RouteKind> kUnderLoop{
      {"trend", RouteKind::Trend},       {"history", RouteKind::History}, {"alarms", RouteKind::Alarms},
      {"events", RouteKind::Events},     {"live", RouteKind::Live},       {"swap", RouteKind::Swap},
      {"setpoint", RouteKind::Setpoint}, {"tune", RouteKind::Tune},       {"disturbance", RouteKind::Disturbance}};
  const std::size_t n = parts.size();
  if (n == 4) {
    route.kind = RouteKind::Status;
  } else if (const auto it = kUnderLoop.find(parts[4]); n == 5 && it != kUnderLoop.end()) {
    route.kind = it->second;
  } else if (n == 7 && parts[4] == "alarms" && parts[6] == "ack") {
    if (!cstr::validCode(parts[5]))
      return errorAnswer(400, "alarm '" + printable(parts[5]) +
                                  "' is invalid; allowed: an alarm id or code of 1..64 letters, digits, '-', '_', '.'");
    route.kind = RouteKind::Ack;
    route.alarm = parts[5];
  } else {
    std::string p;
    for (const auto& part : parts) p += "/" + part;
    return errorAnswer(404, "no such resource '" + printable(p) +
                                "'; under a loop: alarms, events, trend, history, live, swap, setpoint, disturbance, "
                                "tune, alarms/{alarm}/ack");
  }
  return route;
}

std::optional<Answer> Api::checkPost(const HttpRequest& r, const Route& route, const User& user) const {
  const bool post = isPost(route.kind);
  if (post && r.method != "POST")
    return errorAnswer(405, "method " + printable(r.method) + " on " + r.path + " is not allowed; allowed: POST");
  if (!post && r.method != "GET" && r.method != "HEAD")
    return errorAnswer(405, "method " + printable(r.method) + " on " + r.path + " is not allowed; allowed: GET");
  if (!post) return std::nullopt;

  if (route.kind == RouteKind::Tune && user.role != Role::Engineer)
    return errorAnswer(403, "user '" + user.name + "' is " + (user.role == Role::Operator ? "an " : "a ") +
                                roleName(user.role) + "; only an engineer may tune the loop");
  if (!mayOperate(user.role))
    return errorAnswer(403, "user '" + user.name + "' is a viewer; only an operator may change the loop");
  // A form or a no-CORS fetch from another site cannot send this type without a preflight.
  const std::string type = lower(r.content_type.substr(0, r.content_type.find(';')));
  if (type != "application/json")
    return errorAnswer(415, "Content-Type '" + printable(r.content_type) + "' is refused; allowed: application/json");
  if (r.content_length < 0)
    return errorAnswer(411, "Content-Length is missing; allowed: 0.." + std::to_string(policy_.max_body) + " bytes");
  if (static_cast<unsigned long long>(r.content_length) > policy_.max_body)
    return errorAnswer(413, "body of " + std::to_string(r.content_length) + " bytes is too large; allowed: 0.." +
                                std::to_string(policy_.max_body) + " bytes");
  return std::nullopt;
}

std::variant<SupervisorRequest, Answer> Api::parseAction(const Route& route, const std::string& text) {
  json body = json::object();
  const bool blank =
      std::all_of(text.begin(), text.end(), [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; });
  if (!blank || route.kind != RouteKind::Ack) {
    try {
      body = json::parse(text);
    } catch (const json::parse_error& e) {
      return errorAnswer(400, "body is not JSON (byte " + std::to_string(e.byte) + "); allowed: a JSON object");
    } catch (const json::out_of_range&) {
      return errorAnswer(400, "body has a number beyond the range of a double; allowed: finite numbers");
    }
    if (!body.is_object())
      return errorAnswer(400, "body is a JSON " + std::string(body.type_name()) + "; allowed: a JSON object");
  }
  SupervisorRequest s;
  switch (route.kind) {
    case RouteKind::Swap: {
      if (auto e = onlyFields(body, {"controller"})) return *e;
      const auto it = body.find("controller");
      if (it == body.end()) return errorAnswer(400, "field 'controller' is missing; allowed: a controller id");
      if (!it->is_string() || !cstr::validIdentifier(it->get<std::string>()))
        return errorAnswer(400, "field 'controller' = " + printable(it->dump()) +
                                    " is invalid; allowed: a controller id of 1..32 letters, digits, '-', '_'");
      s.args = requests::swap(it->get<std::string>());
      s.summary = "swap to " + it->get<std::string>();
      break;
    }
    case RouteKind::Setpoint: {
      if (auto e = onlyFields(body, {"c_b"})) return *e;
      // Reachability depends on the plant's state: the supervisor decides that (422).
      auto v = numberField(body, "c_b", "[0, reachable] mol/L");
      if (auto* e = std::get_if<Answer>(&v)) return *e;
      const double cb = std::get<double>(v);
      if (cb < 0.0)
        return errorAnswer(
            400, "field 'c_b' = " + shortNumber(cb) + " is out of range; allowed: >= 0 mol/L (and reachable)");
      s.args = requests::setpoint(cb);
      s.summary = "setpoint C_B = " + shortNumber(cb) + " mol/L";
      break;
    }
    case RouteKind::Disturbance: {
      if (auto e = onlyFields(body, {"c_af"})) return *e;
      const std::string range = feedConcentrationRange();
      auto v = numberField(body, "c_af", range);
      if (auto* e = std::get_if<Answer>(&v)) return *e;
      const double caf = std::get<double>(v);
      if (!feedConcentrationAllowed(caf))
        return errorAnswer(400, "field 'c_af' = " + shortNumber(caf) + " is out of range; allowed: " + range);
      s.args = requests::disturb(caf);
      s.summary = "disturbance C_Af = " + shortNumber(caf) + " mol/L";
      break;
    }
    case RouteKind::Tune: return parseTune(body);
    case RouteKind::Ack: {
      if (auto e = onlyFields(body, {})) return *e;
      s.args = requests::ack(route.alarm);
      s.summary = "acknowledge alarm " + route.alarm;
      break;
    }
    default: return errorAnswer(405, "this resource takes no POST");
  }
  return s;
}

std::string percentDecoded(std::string_view text, bool plus_is_space, bool* malformed) {
  auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  if (malformed != nullptr) *malformed = false;
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '+' && plus_is_space) {
      out += ' ';
    } else if (text[i] != '%') {
      out += text[i];
    } else if (i + 2 < text.size() && hex(text[i + 1]) >= 0 && hex(text[i + 2]) >= 0) {
      out += static_cast<char>(hex(text[i + 1]) * 16 + hex(text[i + 2]));
      i += 2;
    } else {
      out += text[i];
      if (malformed != nullptr) *malformed = true;
    }
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> queryPairs(const std::string& query) {
  std::vector<std::pair<std::string, std::string>> out;
  std::size_t i = 0;
  while (i < query.size()) {
    auto j = query.find('&', i);
    if (j == std::string::npos) j = query.size();
    const std::string kv = query.substr(i, j - i);
    i = j + 1;
    if (kv.empty()) continue;
    const auto eq = kv.find('=');
    out.emplace_back(kv.substr(0, eq), eq == std::string::npos ? "" : kv.substr(eq + 1));
  }
  return out;
}

std::variant<double, Answer> Api::parseTrendQuery(const std::string& query) {
  const std::string range = "[" + shortNumber(kMinTrendSeconds) + ", " + shortNumber(kMaxTrendSeconds) + "]";
  double seconds = 60.0;
  for (const auto& [key, value] : queryPairs(query)) {
    if (key != "seconds")
      return errorAnswer(400, "query parameter '" + printable(key) + "' is unknown; allowed: seconds");
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || end != value.c_str() + value.size() || !std::isfinite(v))
      return errorAnswer(400, "seconds = '" + printable(value) + "' is not a number; allowed: " + range);
    if (v < kMinTrendSeconds || v > kMaxTrendSeconds)
      return errorAnswer(400, "seconds = " + shortNumber(v) + " is out of range; allowed: " + range);
    seconds = v;
  }
  return seconds;
}

std::variant<uint64_t, Answer> Api::parseLiveQuery(const std::string& query) {
  if (query.empty()) return uint64_t{0};
  if (query.rfind("after=", 0) != 0 || query.find('&') != std::string::npos)
    return errorAnswer(400, "query '" + printable(query) + "' is invalid; allowed: after=SEQ (a sample number)");
  const std::string value = query.substr(6);
  if (value.empty() || value.size() > 19 ||
      !std::all_of(value.begin(), value.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return errorAnswer(400, "after = '" + printable(value) + "' is invalid; allowed: an integer in [0, 10^19)");
  return static_cast<uint64_t>(std::stoull(value));
}

int Api::statusFor(RouteKind kind, cstr::msg::ReplyCode reply_code) {
  switch (reply_code) {
    case cstr::msg::REPLY_OK: return 200;
    case cstr::msg::REPLY_REFUSED: return kind == RouteKind::Setpoint ? 422 : 409;
    case cstr::msg::REPLY_BAD_REQUEST: return 400;
    case cstr::msg::REPLY_TIMEOUT: return 504;
  }
  return 502;  // a code from a newer supervisor
}

}  // namespace cstr::hmi
