#pragma once
// The HTTP decisions of cstr-hmi, pure (no sockets, no DDS): which route a request names, who
// may use it, what a POST body means as a supervisor request, and which status a reply becomes.
// The HTTP adapter (http_server.cpp) only copies a request in and an Answer out.
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <variant>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cstr/dds/requests.hpp"  // the typed request and its ReplyCode
#include "admission.hpp"
#include "users.hpp"
#include "cstr/feed_range.hpp"

namespace cstr::hmi {

/// What the adapter copies out of an HTTP request (headers absent = empty).
struct HttpRequest {
  std::string method;
  std::string path;   // URL-decoded, without the query
  std::string query;  // after '?', still encoded
  std::string host;
  std::string origin;
  std::string sec_fetch_site;
  std::string content_type;
  std::string authorization;
  long long content_length = -1;  // -1: not given (or chunked)
  bool tls = false;
  std::string peer;  // the client's address, for the failed-login throttle
  std::chrono::steady_clock::time_point received{};
};

/// A complete response: status, JSON (or file) body.
struct Answer {
  int status = 200;
  std::string body;
  std::string content_type = "application/json";
  bool www_authenticate = false;  // 401: tell the client the scheme (Bearer)
  int retry_after_s = 0;          // 429/503: Retry-After, when known
  std::string security_event;     // not empty: the adapter logs it and raises it as an event
};

/// Text from a client, made safe to echo: cstr::printable with the HMI's longer default.
std::string printable(const std::string& text, std::size_t max = 64);

/// %XX decoded, and '+' as a space where a query's form encoding means one (not in a path). A
/// '%' not followed by two hex digits is kept as it is, and reported in *malformed.
std::string percentDecoded(std::string_view text, bool plus_is_space, bool* malformed = nullptr);

/// The `key=value` pairs of a query in order, empty pairs skipped, values still URL-encoded.
std::vector<std::pair<std::string, std::string>> queryPairs(const std::string& query);

/// An error answer: {"ok": false, "status": N, "error": message}.
Answer errorAnswer(int status, const std::string& message);

enum class RouteKind {
  File,
  Loops,
  Status,
  Alarms,
  Events,
  Trend,
  History,
  Live,
  Swap,
  Setpoint,
  Disturbance,
  Ack,
  Tune
};

struct Route {
  RouteKind kind = RouteKind::File;
  std::string loop;
  std::string alarm;
  std::string file;          // RouteKind::File: path under the web root
  std::string content_type;  // RouteKind::File
};

/// A request admitted: its route and, for the API, the user.
struct Admitted {
  Route route;
  std::optional<User> user;
};

struct Policy {
  std::size_t max_body = 4096;             // bytes of a POST body
  std::vector<std::string> allowed_hosts;  // host names (without :port) accepted in Host; empty = any
};

/// What a POST asks of the supervisor.
struct SupervisorRequest {
  cstr::msg::RequestArgs args;  // swap | setpoint | disturb | ack | tune (cstr/dds/requests.hpp)
  std::string summary;          // for the operator event: "swap to hybrid"
};

inline constexpr double kMinTrendSeconds = 1.0;
inline constexpr double kMaxTrendSeconds = 1800.0;

/// --listen ADDR:PORT: an IPv4 address (or [IPv6]) and a port in [0, 65535] (0 = any free one).
/// Throws cstr::ParameterError naming the value and what is allowed.
struct ListenAddress {
  std::string address;
  int port = 0;
  /// The Host names a browser uses for it: 127.0.0.1 and localhost for loopback, none (any)
  /// for a wildcard address (docs/hmi.md, "Security").
  [[nodiscard]] std::vector<std::string> hostNames() const;
  /// 127.0.0.0/8 or [::1]: plain HTTP there never leaves the host.
  [[nodiscard]] bool loopback() const;
};
ListenAddress parseListen(const std::string& text);

class Api {
 public:
  Api(UserTable users, std::vector<std::string> loops, Policy policy = {}, AdmissionLimits limits = {});

  /// The decision on the request line and headers, before any body is read: the route and user,
  /// or the error to send (400 bad path, 403 cross origin / a viewer's POST / an operator's
  /// tune, 401, 404, 405, 411, 413, 415, 429 after too many failed logins from r.peer).
  [[nodiscard]] std::variant<Admitted, Answer> admit(const HttpRequest& r) const;

  /// The body of an admitted POST as a supervisor request, or a 400 naming the field and range.
  [[nodiscard]] static std::variant<SupervisorRequest, Answer> parseAction(const Route& route, const std::string& body);

  /// `seconds=S` of /trend: S in [1, 1800], 60 when absent; or a 400 naming the parameter.
  [[nodiscard]] static std::variant<double, Answer> parseTrendQuery(const std::string& query);

  /// `after=SEQ` of /live: only samples after SEQ (0 when absent: from the next sample on).
  [[nodiscard]] static std::variant<uint64_t, Answer> parseLiveQuery(const std::string& query);

  /// The HTTP status of a supervisor reply code: a refused setpoint is 422 (unreachable), other
  /// refusals 409.
  [[nodiscard]] static int statusFor(RouteKind kind, cstr::msg::ReplyCode reply_code);

  [[nodiscard]] const std::vector<std::string>& loops() const noexcept { return loops_; }
  [[nodiscard]] std::size_t maxBody() const noexcept { return policy_.max_body; }

  /// A new --users table (an operator added or revoked): requests admitted from now on use it.
  void replaceUsers(UserTable users) const;

 private:
  [[nodiscard]] std::optional<Answer> checkOrigin(const HttpRequest& r) const;
  [[nodiscard]] std::variant<User, Answer> authenticate(const HttpRequest& r) const;
  [[nodiscard]] std::variant<Route, Answer> route(const std::vector<std::string>& parts) const;
  [[nodiscard]] std::optional<Answer> checkPost(const HttpRequest& r, const Route& route, const User& user) const;

  std::shared_ptr<const UserTable> users() const;

  mutable std::mutex users_mutex_;
  mutable std::shared_ptr<const UserTable> users_;
  std::vector<std::string> loops_;
  Policy policy_;
  std::unique_ptr<LoginThrottle> throttle_;  // state, behind a const API: thread-safe itself
};

}  // namespace cstr::hmi
