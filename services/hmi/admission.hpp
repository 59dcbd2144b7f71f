#pragma once
// Who gets a share of cstr-hmi, before and beside what a request asks (docs/hmi.md, "An operator
// is always answered"): connections per client address and in total, live streams per user and
// in total, and failed logins per client address. Pure (no sockets, no clock of its own) and
// thread-safe, so the HTTP adapter asks and the unit tests drive time by hand.
#include <chrono>
#include <cstddef>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace cstr::hmi {

struct AdmissionLimits {
  std::size_t connections_per_address = 32;  // one browser opens 6; a NAT'd control room a few more
  std::size_t connections_total = 1024;
  std::size_t streams_per_user = 8;  // one page holds one; a few tabs and a wall screen
  std::size_t streams_total = 64;
  std::size_t failed_logins = 5;  // per address and window, before 429
  std::chrono::seconds failed_login_window{60};
};

/// Connections and live streams held, refused past their caps.
class ConnectionBudget {
 public:
  explicit ConnectionBudget(AdmissionLimits limits = {}) : limits_(limits) {}

  /// A new connection from `address`: true if it may stay (then release() it when it closes).
  [[nodiscard]] bool openConnection(const std::string& address);
  void closeConnection(const std::string& address);

  /// A live stream for `user`: nullopt if it may open (then closeStream() it), else the reason
  /// (an HTTP status 429 for the user's cap, 503 for the server's, and the message).
  struct Refusal {
    int status;
    std::string message;
  };
  [[nodiscard]] std::optional<Refusal> openStream(const std::string& user);
  void closeStream(const std::string& user);

  [[nodiscard]] std::size_t connections() const;
  [[nodiscard]] std::size_t streams() const;
  [[nodiscard]] const AdmissionLimits& limits() const noexcept { return limits_; }

 private:
  AdmissionLimits limits_;
  mutable std::mutex mutex_;
  std::map<std::string, std::size_t> by_address_;
  std::map<std::string, std::size_t> by_user_;
  std::size_t connections_ = 0;
  std::size_t streams_ = 0;
};

/// Failed logins per client address in a sliding window. Past the limit, the address gets 429
/// for every API request, whatever its token, until the window has room again: a token cannot
/// be ground from the network, and a blocked address learns nothing from its tries.
class LoginThrottle {
 public:
  using Clock = std::chrono::steady_clock;
  explicit LoginThrottle(AdmissionLimits limits = {}) : limits_(limits) {}

  /// How long `address` must wait before its next try counts, or nullopt if it may try now.
  [[nodiscard]] std::optional<std::chrono::seconds> blocked(const std::string& address, Clock::time_point now) const;
  /// Records a failed login; true when this failure is the one that blocks the address (once
  /// per blocking, for the event that names it).
  bool failed(const std::string& address, Clock::time_point now);
  [[nodiscard]] std::size_t limit() const noexcept { return limits_.failed_logins; }

 private:
  void expire(std::deque<Clock::time_point>& tries, Clock::time_point now) const;

  AdmissionLimits limits_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::deque<Clock::time_point>> failures_;
};

}  // namespace cstr::hmi
